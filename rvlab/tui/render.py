"""Camera frames for the live view: a renderer thread and half-block conversion.

`image_to_strips(img)` turns an RGB image (h, w, 3) into terminal lines: each cell is `▀` with the upper
pixel as foreground and the lower as background (truecolor), so one terminal row shows two pixel rows.
`FrameRenderer` is a daemon thread owning a `rvlab.sim.camera.SceneRenderer` (a private pybullet client,
created lazily in that thread so the first screen never waits for pybullet). It keeps only the newest
observation, draws at most `max_hz` frames a second at the view's current size, and hands the finished
strips to a callback (which posts them to the app).
"""

from __future__ import annotations

import threading
import time
from typing import Any, Callable

from rich.color import Color
from rich.segment import Segment
from rich.style import Style
from textual.strip import Strip

HALF = "\u2580"  # ▀
_STYLE_CACHE: dict[tuple[int, int, int, int, int, int], Style] = {}


def _style(key: tuple[int, int, int, int, int, int]) -> Style:
    style = _STYLE_CACHE.get(key)
    if style is None:
        if len(_STYLE_CACHE) > 50_000:
            _STYLE_CACHE.clear()
        style = Style(color=Color.from_rgb(key[0], key[1], key[2]), bgcolor=Color.from_rgb(key[3], key[4], key[5]))
        _STYLE_CACHE[key] = style
    return style


def image_to_strips(img: Any) -> list[Strip]:
    """RGB uint8 image (h, w, 3) -> ceil(h/2) strips of width w (runs of equal cells merged)."""
    import numpy as np

    arr = np.asarray(img, dtype=np.uint8)
    h, w = arr.shape[0], arr.shape[1]
    if h % 2:
        arr = np.concatenate([arr, np.zeros((1, w, 3), dtype=np.uint8)], axis=0)
    rows = arr.reshape(-1, 2, w, 3)
    strips: list[Strip] = []
    for pair in rows:
        cells = np.concatenate([pair[0], pair[1]], axis=1).tolist()  # w lists of 6 ints
        segments: list[Segment] = []
        run_key: tuple[int, ...] | None = None
        run = 0
        for cell in cells:
            key = tuple(cell)
            if key == run_key:
                run += 1
                continue
            if run_key is not None:
                segments.append(Segment(HALF * run, _style(run_key)))  # type: ignore[arg-type]
            run_key, run = key, 1
        if run_key is not None:
            segments.append(Segment(HALF * run, _style(run_key)))  # type: ignore[arg-type]
        strips.append(Strip(segments, w))
    return strips


def scene_observation(spec: Any) -> dict[str, Any]:
    """An observation of a scene's initial layout (for the view before the loop's first frame)."""
    objects = {o.name: {"position": [o.position[0], o.position[1], o.size[2] / 2], "yaw": o.yaw,
                        "size": list(o.size), "color": o.color, "shape": o.shape} for o in spec.objects}
    home = [0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398]
    box = None
    if spec.box is not None:
        box = {"position": [spec.box.position[0], spec.box.position[1], 0.006],
               "size": [spec.box.inner_size[0], spec.box.inner_size[1], spec.box.wall_height]}
    return {"ee_position": [0.307, 0.0, 0.485], "gripper_width": 0.08, "joint_positions": home, "holding": None,
            "objects": objects, "box": box, "sim_time_s": 0.0}


class FrameRenderer(threading.Thread):
    """Renders the newest observation at the view's size, at most `max_hz` times a second."""

    def __init__(self, make_renderer: Callable[[], Any], deliver: Callable[[dict[str, Any], list[Strip] | None], None],
                 max_hz: float = 20.0) -> None:
        super().__init__(name="rvlab-frame-renderer", daemon=True)
        self._make = make_renderer
        self._deliver = deliver
        self._period = 1.0 / max_hz
        self._cond = threading.Condition()
        self._latest: dict[str, Any] | None = None
        self._last_drawn: dict[str, Any] | None = None
        self._size = (48, 16)  # cells (width, rows)
        self._dirty = False
        self._stopped = False
        self.error: str | None = None
        self.frames = 0
        self.render_s = 0.0

    def submit(self, observation: dict[str, Any]) -> None:
        with self._cond:
            self._latest = observation
            self._dirty = True
            self._cond.notify()

    def set_size(self, width: int, rows: int) -> None:
        width, rows = max(4, int(width)), max(2, int(rows))
        with self._cond:
            if (width, rows) == self._size:
                return
            self._size = (width, rows)
            if self._latest is None and self._last_drawn is not None:
                self._latest = self._last_drawn
            self._dirty = self._latest is not None
            self._cond.notify()

    def stop(self) -> None:
        with self._cond:
            self._stopped = True
            self._cond.notify()

    def run(self) -> None:
        renderer = None
        try:
            renderer = self._make()
        except Exception as exc:  # pybullet missing or broken: positions still show, the image does not
            self.error = f"{type(exc).__name__}: {exc}"
        last = 0.0
        try:
            while True:
                with self._cond:
                    while not self._dirty and not self._stopped:
                        self._cond.wait()
                    if self._stopped:
                        return
                    obs, self._latest, self._dirty = self._latest, None, False
                    width, rows = self._size
                if obs is None:
                    continue
                wait = last + self._period - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
                    with self._cond:  # a newer observation arrived while waiting: draw that one
                        if self._latest is not None:
                            obs, self._latest, self._dirty = self._latest, None, False
                        width, rows = self._size
                last = time.monotonic()
                strips = None
                if renderer is not None:
                    try:
                        t0 = time.perf_counter()
                        strips = image_to_strips(renderer.render(obs, width, rows * 2))
                        self.render_s = time.perf_counter() - t0
                        self.frames += 1
                    except Exception as exc:
                        self.error = f"{type(exc).__name__}: {exc}"
                self._last_drawn = obs
                self._deliver(obs, strips)
        finally:
            if renderer is not None:
                try:
                    renderer.close()
                except Exception:
                    pass
