"""Scene descriptions: `scenes/*.toml` -> validated `SceneSpec`, plus seeded layouts.

Scenes are data, not code (ManiSkill-style registered units), so a new world needs no Python. Every
validation error names the file and the field and says what is allowed, because scene files are written by
hand.
"""

from __future__ import annotations

import math
import random
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, TypeVar

from rvlab.config import SCENES_DIR
from rvlab.filesize import FileTooLarge, read_at_most
from rvlab.sim.fixtures import FIXTURE_TABLES, DrawerSpec, LidBoxSpec, parse_drawer, parse_lid_box
from rvlab.nesting import NestingError, loads_toml

MAX_SCENE_FILE_BYTES = 1_000_000
"""A scene file is a few kilobytes of TOML; the cap is checked before the bytes are read (rvlab.filesize)."""
WORKSPACE_X = (0.3, 0.7)
WORKSPACE_Y = (-0.4, 0.4)
"""The reachable table area (x, y in metres, robot base at the origin), the one definition: scenes are validated
against it here, and the agents lay out and check targets in it (`rvlab.goals.table` imports it)."""
SHAPES = ("box", "cylinder")
COLORS: dict[str, tuple[float, float, float, float]] = {
    "red": (0.85, 0.12, 0.12, 1.0),
    "green": (0.15, 0.7, 0.2, 1.0),
    "blue": (0.15, 0.3, 0.9, 1.0),
    "yellow": (0.95, 0.85, 0.1, 1.0),
    "purple": (0.55, 0.2, 0.75, 1.0),
    "orange": (0.95, 0.5, 0.1, 1.0),
    "white": (0.92, 0.92, 0.92, 1.0),
    "black": (0.12, 0.12, 0.12, 1.0),
    "brown": (0.55, 0.38, 0.22, 1.0),
    "gray": (0.5, 0.5, 0.5, 1.0),
}


class SceneError(ValueError):
    """A scene file is missing or invalid; the message names the file and field."""


@dataclass(frozen=True)
class ObjectSpec:
    name: str
    shape: str
    size: tuple[float, float, float]  # box: x, y, z extents; cylinder: diameter, diameter, height
    mass: float
    color: str
    friction: float
    position: tuple[float, float]  # xy of the centre; it rests on the table
    yaw: float = 0.0

    @property
    def footprint_radius(self) -> float:
        return math.hypot(self.size[0], self.size[1]) / 2 if self.shape == "box" else self.size[0] / 2

    @property
    def rgba(self) -> tuple[float, float, float, float]:
        return COLORS[self.color]


@dataclass(frozen=True)
class BoxSpec:
    """An open container with collision walls; `position` is the xy of its centre."""

    name: str
    position: tuple[float, float]
    inner_size: tuple[float, float]
    wall_height: float
    wall_thickness: float
    floor_thickness: float
    color: str

    @property
    def footprint_radius(self) -> float:
        return math.hypot(self.inner_size[0] + 2 * self.wall_thickness, self.inner_size[1] + 2 * self.wall_thickness) / 2


@dataclass(frozen=True)
class LayoutSpec:
    region_x: tuple[float, float] = (0.35, 0.65)
    region_y: tuple[float, float] = (-0.32, 0.32)
    min_clearance: float = 0.04
    yaw_range: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True)
class SceneSpec:
    name: str
    description: str
    path: Path
    table_friction: float
    base_position: tuple[float, float, float]
    objects: tuple[ObjectSpec, ...]
    box: BoxSpec | None
    layout: LayoutSpec
    seed: int | None = None
    drawers: tuple[DrawerSpec, ...] = ()
    lid_boxes: tuple[LidBoxSpec, ...] = ()

    @property
    def fixtures(self) -> tuple[DrawerSpec | LidBoxSpec, ...]:
        """The articulated fixtures (rvlab.sim.fixtures); empty for a scene of objects and an open box."""
        return (*self.drawers, *self.lid_boxes)

    @property
    def object_names(self) -> list[str]:
        return [o.name for o in self.objects]

    def object(self, name: str) -> ObjectSpec:
        for obj in self.objects:
            if obj.name == name:
                return obj
        raise KeyError(name)

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "description": self.description,
            "seed": self.seed,
            "objects": [
                {"name": o.name, "shape": o.shape, "size": list(o.size), "mass": o.mass, "color": o.color,
                 "friction": o.friction, "position": [o.position[0], o.position[1], o.size[2] / 2], "yaw": o.yaw}
                for o in self.objects
            ],
            "box": None if self.box is None else {
                "name": self.box.name, "position": [*self.box.position, self.box.floor_thickness],
                "inner_size": list(self.box.inner_size), "wall_height": self.box.wall_height,
            },
            **({"fixtures": [_fixture_dict(f) for f in self.fixtures]} if self.fixtures else {}),
        }


def _fixture_dict(f: DrawerSpec | LidBoxSpec) -> dict[str, Any]:
    """A fixture as `scene show --json` gives it (its joint: kind, name, limits)."""
    drawer = isinstance(f, DrawerSpec)
    return {"name": f.name, "kind": "drawer" if drawer else "lid_box", "position": list(f.position), "yaw": f.yaw,
            "joint": {"name": f.name if drawer else f"{f.name}_lid", "type": "prismatic" if drawer else "revolute",
                      "limits": list(f.limits), "unit": "m" if drawer else "rad"}}


# --- parsing ---------------------------------------------------------------------------------------------


class _Reader:
    """Typed field access that produces errors like `scenes/x.toml: objects[2].size: ...`."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, where: str, message: str) -> SceneError:
        return SceneError(f"{self.path}: {where}: {message}")

    def number(self, table: dict, key: str, where: str, default: float | None = None, positive: bool = False) -> float:
        if key not in table:
            if default is None:
                raise self.fail(f"{where}.{key}", "missing (a number is required)")
            return default
        value = table[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise self.fail(f"{where}.{key}", f"expected a finite number, got {value!r}")
        if positive and value <= 0:
            raise self.fail(f"{where}.{key}", f"must be > 0, got {value!r}")
        return float(value)

    def vector(self, table: dict, key: str, where: str, length: int, default: tuple | None = None,
               positive: bool = False) -> tuple[float, ...]:
        if key not in table:
            if default is None:
                raise self.fail(f"{where}.{key}", f"missing (a list of {length} numbers is required)")
            return default
        value = table[key]
        if not isinstance(value, list) or len(value) != length:
            raise self.fail(f"{where}.{key}", f"expected a list of {length} numbers, got {value!r}")
        out = []
        for item in value:
            if isinstance(item, bool) or not isinstance(item, (int, float)) or not math.isfinite(item):
                raise self.fail(f"{where}.{key}", f"expected numbers, got {item!r}")
            if positive and item <= 0:
                raise self.fail(f"{where}.{key}", f"every value must be > 0, got {item!r}")
            out.append(float(item))
        return tuple(out)

    def string(self, table: dict, key: str, where: str, default: str | None = None,
               choices: tuple[str, ...] | None = None) -> str:
        if key not in table:
            if default is None:
                raise self.fail(f"{where}.{key}", "missing (a string is required)")
            return default
        value = table[key]
        if not isinstance(value, str) or not value:
            raise self.fail(f"{where}.{key}", f"expected a non-empty string, got {value!r}")
        if choices is not None and value not in choices:
            raise self.fail(f"{where}.{key}", f"{value!r} is not one of {', '.join(choices)}")
        return value

    def table(self, data: dict, key: str, required: bool = False) -> dict:
        value = data.get(key, {})
        if key not in data and required:
            raise self.fail(key, "missing table")
        if not isinstance(value, dict):
            raise self.fail(key, "expected a table")
        return value

    def only(self, table: dict, where: str, allowed: set[str]) -> None:
        for key in table:
            if key not in allowed:
                raise self.fail(f"{where}.{key}", f"unknown field; allowed: {', '.join(sorted(allowed))}")


def _parse_object(r: _Reader, raw: Any, index: int) -> ObjectSpec:
    where = f"objects[{index}]"
    if not isinstance(raw, dict):
        raise r.fail(where, "expected a table ([[objects]])")
    r.only(raw, where, {"name", "shape", "size", "mass", "color", "friction", "position", "yaw"})
    name = r.string(raw, "name", where)
    if not name.replace("_", "").isalnum():
        raise r.fail(f"{where}.name", f"{name!r} must be letters, digits and underscores")
    shape = r.string(raw, "shape", where, choices=SHAPES)
    size = r.vector(raw, "size", where, 3, positive=True)
    if shape == "cylinder" and size[0] != size[1]:
        raise r.fail(f"{where}.size", "a cylinder's first two values (diameter) must be equal")
    if max(size) > 0.2:
        raise r.fail(f"{where}.size", f"{list(size)} is larger than the gripper can handle (max 0.2 m)")
    color = r.string(raw, "color", where, default="gray", choices=tuple(COLORS))
    position = r.vector(raw, "position", where, 2)
    return ObjectSpec(
        name=name, shape=shape, size=size,  # type: ignore[arg-type]
        mass=r.number(raw, "mass", where, default=0.1, positive=True), color=color,
        friction=r.number(raw, "friction", where, default=1.0, positive=True),
        position=position, yaw=r.number(raw, "yaw", where, default=0.0),  # type: ignore[arg-type]
    )


def _parse_box(r: _Reader, raw: dict) -> BoxSpec:
    r.only(raw, "box", {"name", "position", "inner_size", "wall_height", "wall_thickness", "floor_thickness", "color"})
    return BoxSpec(
        name=r.string(raw, "name", "box", default="box"),
        position=r.vector(raw, "position", "box", 2),  # type: ignore[arg-type]
        inner_size=r.vector(raw, "inner_size", "box", 2, positive=True),  # type: ignore[arg-type]
        wall_height=r.number(raw, "wall_height", "box", positive=True),
        wall_thickness=r.number(raw, "wall_thickness", "box", default=0.008, positive=True),
        floor_thickness=r.number(raw, "floor_thickness", "box", default=0.006, positive=True),
        color=r.string(raw, "color", "box", default="brown", choices=tuple(COLORS)),
    )


_Fixture = TypeVar("_Fixture", DrawerSpec, LidBoxSpec)


def _check_layout(r: _Reader, objects: tuple[ObjectSpec, ...], box: BoxSpec | None, clearance: float = 0.0,
                  fixtures: tuple[DrawerSpec | LidBoxSpec, ...] = ()) -> None:
    """Objects must not overlap each other, the box or a fixture (a drawer counted pulled out), and must start
    inside the reachable workspace."""
    placed: list[tuple[str, float, float, float]] = [(o.name, *o.position, o.footprint_radius) for o in objects]
    if box is not None:
        placed.append((box.name, *box.position, box.footprint_radius))
    placed += [(f.name, *f.footprint_centre(), f.footprint_radius) for f in fixtures]
    for i, (name, x, y, rad) in enumerate(placed):
        if not (WORKSPACE_X[0] <= x <= WORKSPACE_X[1] and WORKSPACE_Y[0] <= y <= WORKSPACE_Y[1]):
            raise r.fail(f"{name}.position", f"[{x}, {y}] is outside the workspace x in {list(WORKSPACE_X)}, "
                                              f"y in {list(WORKSPACE_Y)}")
        for other, ox, oy, orad in placed[:i]:
            gap = math.hypot(x - ox, y - oy) - rad - orad
            if gap < clearance:
                raise r.fail(f"{name}.position", f"overlaps {other} (footprints {gap * 1000:.0f} mm apart); "
                                                  "move one of them")


def parse_scene(text: str, path: Path) -> SceneSpec:
    r = _Reader(path)
    try:
        data = loads_toml(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{path}: not valid TOML: {exc}") from None
    except NestingError as exc:
        raise SceneError(f"{path}: {exc}") from None
    r.only(data, "(top level)", {"scene", "table", "robot", "layout", "objects", "box", *FIXTURE_TABLES})
    head = r.table(data, "scene", required=True)
    r.only(head, "scene", {"name", "description"})
    table = r.table(data, "table")
    r.only(table, "table", {"kind", "friction"})
    r.string(table, "kind", "table", default="plane", choices=("plane",))
    robot = r.table(data, "robot")
    r.only(robot, "robot", {"base_position"})
    layout_raw = r.table(data, "layout")
    r.only(layout_raw, "layout", {"region_x", "region_y", "min_clearance", "yaw_range"})
    layout = LayoutSpec(
        region_x=r.vector(layout_raw, "region_x", "layout", 2, default=LayoutSpec.region_x),  # type: ignore[arg-type]
        region_y=r.vector(layout_raw, "region_y", "layout", 2, default=LayoutSpec.region_y),  # type: ignore[arg-type]
        min_clearance=r.number(layout_raw, "min_clearance", "layout", default=LayoutSpec.min_clearance),
        yaw_range=r.vector(layout_raw, "yaw_range", "layout", 2, default=(0.0, 0.0)),  # type: ignore[arg-type]
    )
    raw_objects = data.get("objects", [])
    if not isinstance(raw_objects, list) or not raw_objects:
        raise r.fail("objects", "at least one [[objects]] table is required")
    objects = tuple(_parse_object(r, raw, i) for i, raw in enumerate(raw_objects))
    names = [o.name for o in objects]
    box = _parse_box(r, r.table(data, "box")) if "box" in data else None
    if box is not None:
        names.append(box.name)
    drawers = tuple(parse_drawer(r, raw, i, tuple(COLORS)) for i, raw in enumerate(_array(r, data, "drawers")))
    lid_boxes = tuple(parse_lid_box(r, raw, i, tuple(COLORS)) for i, raw in enumerate(_array(r, data, "lid_boxes")))
    names += [f.name for f in (*drawers, *lid_boxes)]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise r.fail("objects", f"duplicate names: {', '.join(duplicates)}")
    _check_layout(r, objects, box, fixtures=(*drawers, *lid_boxes))
    return SceneSpec(
        name=r.string(head, "name", "scene"),
        description=r.string(head, "description", "scene", default=""),
        path=path,
        table_friction=r.number(table, "friction", "table", default=0.8, positive=True),
        base_position=r.vector(robot, "base_position", "robot", 3, default=(0.0, 0.0, 0.0)),  # type: ignore[arg-type]
        objects=objects,
        box=box,
        layout=layout,
        drawers=drawers,
        lid_boxes=lid_boxes,
    )


def _array(r: _Reader, data: dict, key: str) -> list:
    value = data.get(key, [])
    if not isinstance(value, list):
        raise r.fail(key, f"expected an array of tables ([[{key}]])")
    return value


def scene_files(directory: Path = SCENES_DIR) -> dict[str, Path]:
    return {p.stem: p for p in sorted(directory.glob("*.toml"))}


def list_scenes(directory: Path = SCENES_DIR) -> list[SceneSpec]:
    return [load_scene(path) for path in scene_files(directory).values()]


def load_scene(name_or_path: str | Path, seed: int | None = None, directory: Path = SCENES_DIR) -> SceneSpec:
    """Load a scene by name (`scenes/NAME.toml`) or path; with a seed, randomise the layout reproducibly."""
    path = Path(name_or_path)
    if path.suffix != ".toml":
        files = scene_files(directory)
        if str(name_or_path) not in files:
            known = ", ".join(files) or "(none)"
            raise SceneError(f"unknown scene {str(name_or_path)!r}; scenes are: {known} (or give the path of a "
                             "scene .toml)")
        path = files[str(name_or_path)]
    if not path.is_file():
        raise SceneError(f"{path}: scene file not found")
    try:
        text = read_at_most(path, MAX_SCENE_FILE_BYTES).decode("utf-8")
    except FileTooLarge as exc:
        raise SceneError(f"{exc} (a scene file)") from None
    except UnicodeDecodeError as exc:
        raise SceneError(f"{path}: byte {exc.start} is not UTF-8 text") from None
    spec = parse_scene(text, path)
    return randomize(spec, seed) if seed is not None else spec


def randomize(spec: SceneSpec, seed: int) -> SceneSpec:
    """Seeded layout: rejection-sample positions (and yaws) with `min_clearance` between footprints."""
    rng = random.Random(seed)
    layout = spec.layout
    for _ in range(200):
        placed: list[tuple[float, float, float]] = []
        box = spec.box
        if box is not None:
            box = replace(box, position=_sample_free(rng, layout, box.footprint_radius, placed))
            placed.append((*box.position, box.footprint_radius))
        try:
            drawers = tuple(_place_fixture(rng, layout, f, placed) for f in spec.drawers)
            lid_boxes = tuple(_place_fixture(rng, layout, f, placed) for f in spec.lid_boxes)
        except _NoRoom:
            continue
        objects = []
        try:
            for obj in spec.objects:
                xy = _sample_free(rng, layout, obj.footprint_radius, placed)
                placed.append((*xy, obj.footprint_radius))
                objects.append(replace(obj, position=xy, yaw=round(rng.uniform(*layout.yaw_range), 4)))
        except _NoRoom:
            continue
        if spec.fixtures:
            return replace(spec, objects=tuple(objects), box=box, seed=seed, drawers=drawers, lid_boxes=lid_boxes)
        return replace(spec, objects=tuple(objects), box=box, seed=seed)
    raise SceneError(f"{spec.path}: layout: cannot place {len(spec.objects)} objects with min_clearance "
                     f"{layout.min_clearance} in the region; enlarge layout.region_x/region_y or reduce the clearance")


class _NoRoom(Exception):
    pass


def _span(region: tuple[float, float], radius: float) -> tuple[float, float]:
    low, high = region[0] + radius, region[1] - radius
    return (low, high) if low <= high else ((region[0] + region[1]) / 2,) * 2


def _place_fixture(rng: random.Random, layout: LayoutSpec, fixture: _Fixture,
                   placed: list[tuple[float, float, float]]) -> _Fixture:
    """A fixture's seeded spot: its footprint (a drawer's counted pulled out) free, its yaw as in the file."""
    centre = fixture.footprint_centre()
    dx, dy = fixture.position[0] - centre[0], fixture.position[1] - centre[1]
    cx, cy = _sample_free(rng, layout, fixture.footprint_radius, placed)
    placed.append((cx, cy, fixture.footprint_radius))
    return replace(fixture, position=(round(cx + dx, 4), round(cy + dy, 4)))


def _sample_free(rng: random.Random, layout: LayoutSpec, radius: float,
                 placed: list[tuple[float, float, float]]) -> tuple[float, float]:
    # A footprint wider than the region (a drawer pulled out) keeps its centre in the region's middle.
    x_lo, x_hi = _span(layout.region_x, radius)
    y_lo, y_hi = _span(layout.region_y, radius)
    for _ in range(500):
        x = round(rng.uniform(x_lo, x_hi), 4)
        y = round(rng.uniform(y_lo, y_hi), 4)
        if all(math.hypot(x - px, y - py) >= radius + pr + layout.min_clearance for px, py, pr in placed):
            return (x, y)
    raise _NoRoom()
