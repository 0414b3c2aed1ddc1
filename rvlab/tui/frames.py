"""The world's pictures in the lab (`FrameFeed`): starting the frame renderer, feeding it the loop's
observations and keeping the newest one the lab showed.

Why an object the app holds: frames are their own traffic with their own thread. It is handed the settings
(which scene to draw first) and the app's `post`; the loop's thread hands it observations (`submit`),
`render.FrameRenderer` turns them into Strips and posts `FrameRendered`, and the app's thin handler passes
the newest to the world view (`shown`). Nothing here imports textual.
"""

from __future__ import annotations

from typing import Any, Callable

from rvlab.config import Settings
from rvlab.tui.messages import FrameRendered


class FrameFeed:
    """The renderer and the newest observation; see the module docstring."""

    def __init__(self, settings: Callable[[], Settings], post: Callable[[Any], Any]) -> None:
        self.settings = settings
        self.post = post
        self.renderer: Any = None
        self.current_observation: dict[str, Any] | None = None

    def start(self, width: int, height: int) -> None:
        """Start the renderer thread for a world view of this size; it draws the scene's layout first."""
        from rvlab.tui.render import FrameRenderer

        settings = self.settings()

        def make() -> Any:
            from rvlab.sim.camera import SceneRenderer
            from rvlab.sim.scene import load_scene
            from rvlab.tui.render import scene_observation

            spec = load_scene(settings.sim.scene, settings.sim.seed)
            renderer = SceneRenderer(spec)
            if self.current_observation is None:
                self.renderer.submit(scene_observation(spec))
            return renderer

        self.renderer = FrameRenderer(make, lambda obs, strips: self.post(FrameRendered(obs, strips)))
        self.renderer.set_size(width, height)
        self.renderer.start()

    def submit(self, observation: dict[str, Any]) -> None:
        """An observation to draw (from the loop's thread, or the lab for a state it learnt from an event)."""
        renderer = self.renderer
        if renderer is not None:
            renderer.submit(observation)
        else:
            self.post(FrameRendered(observation, None))

    def shown(self, message: FrameRendered) -> str:
        """Keep what the lab now shows; returns the world view's placeholder text ('' when it has an image)."""
        self.current_observation = message.observation
        if message.strips is None and self.renderer is not None and self.renderer.error:
            return f"no camera image ({self.renderer.error}); positions on the right"
        return ""

    def resize(self, width: int, height: int) -> None:
        if self.renderer is not None:
            self.renderer.set_size(width, height)

    def stop(self) -> None:
        if self.renderer is not None:
            self.renderer.stop()

    def observation_for_person(self) -> dict[str, Any]:
        """The world as the lab last saw it, else the scene's initial layout (to check a typed task against)."""
        if self.current_observation is not None:
            return self.current_observation
        try:
            from rvlab.sim.scene import load_scene
            from rvlab.tui.render import scene_observation

            settings = self.settings()
            return scene_observation(load_scene(settings.sim.scene, settings.sim.seed))
        except Exception:
            return {}
