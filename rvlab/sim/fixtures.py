"""Articulated fixtures of a scene file as data: a cabinet with a drawer and a box with a hinged lid.

Why a module of its own: `scene.py` parses the movable objects and the open box, whose building and stepping
every old recording depends on; these kinds are new, so their specs, validation and footprints live here and a
scene without them parses and builds exactly as before. Each spec says what PyBullet needs (joint type, axis,
limits, friction, damping, the handle's pose in the moving part's frame) and nothing about how a skill opens it.

Frames: a cabinet's origin is the centre of its footprint on the table; its front (the drawer's side) faces
local -x, turned by `yaw` about z. The drawer's frame is the centre of its front panel's outer face when
closed; the joint value is how far it is pulled out (metres, along the front's outward normal). A lidded box's
origin is the centre of its floor's footprint; its hinge runs along local y on the top of the back wall (local
+x); the joint value is the lid's angle (radians, 0 closed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

__all__ = ["DrawerSpec", "LidBoxSpec", "parse_drawer", "parse_lid_box", "FIXTURE_TABLES"]

FIXTURE_TABLES = ("drawers", "lid_boxes")
"""The scene file's arrays of tables for these kinds ([[drawers]], [[lid_boxes]])."""
MAX_WIDTH_GRASP = 0.07  # m: a handle must fit between the open fingers (0.08 m) with room to spare
MAX_FIXTURE_SIZE = 0.3  # m: a fixture larger than this does not fit the reachable table area with room to work
WALL = 0.01  # m: the thickness of a cabinet's and a drawer's panels
GAP = 0.002  # m: the clearance between a drawer and its cabinet
LID_LIP = 0.01  # m: how far a lid overhangs its box's front wall


class _Fields(Protocol):
    """The typed field reader of `scene.py` (passed in, so this module does not import it back)."""

    def fail(self, where: str, message: str) -> Exception: ...
    def number(self, table: dict, key: str, where: str, default: float | None = None,
               positive: bool = False) -> float: ...
    def vector(self, table: dict, key: str, where: str, length: int, default: tuple | None = None,
               positive: bool = False) -> tuple[float, ...]: ...
    def string(self, table: dict, key: str, where: str, default: str | None = None,
               choices: tuple[str, ...] | None = None) -> str: ...
    def only(self, table: dict, where: str, allowed: set[str]) -> None: ...


@dataclass(frozen=True)
class DrawerSpec:
    """A static cabinet with one drawer on a prismatic joint; the drawer is an open tray with a handle."""

    name: str  # the drawer's (and the joint's) name; the cabinet is `name` + "_cabinet" in the world
    position: tuple[float, float]
    yaw: float
    size: tuple[float, float, float]  # the cabinet's outer extents (x depth, y width, z height)
    limits: tuple[float, float]  # the joint's travel, metres out from closed
    friction: float  # N: Coulomb friction of the slide (a velocity motor with this force holds it still)
    damping: float  # N s/m
    drawer_mass: float
    handle_position: tuple[float, float, float]  # the handle's centre in the drawer's frame
    handle_size: tuple[float, float, float]
    color: str

    @property
    def joint_range(self) -> tuple[float, float]:
        return self.limits

    @property
    def tray_height(self) -> float:
        """The tray's walls, floor included: lower than the opening, so the cabinet's top never scrapes them."""
        return self.size[2] - 3 * WALL - GAP

    @property
    def inner_size(self) -> tuple[float, float, float]:
        """The drawer tray's inside (x depth, y width, z depth above its floor)."""
        sx, sy, _ = self.size
        return (sx - 3 * WALL - GAP, sy - 4 * WALL - 2 * GAP, self.tray_height - WALL)

    @property
    def floor_z(self) -> float:
        """Height of the tray's floor top above the table."""
        return WALL + GAP / 2 + WALL

    @property
    def footprint_radius(self) -> float:
        """Covers the cabinet and the drawer pulled fully out (the footprint is centred `footprint_centre`)."""
        return math.hypot((self.size[0] + self.limits[1] + self.handle_size[0]) / 2, self.size[1] / 2)

    def footprint_centre(self, position: tuple[float, float] | None = None) -> tuple[float, float]:
        x, y = self.position if position is None else position
        shift = (self.limits[1] + self.handle_size[0]) / 2
        return (x - shift * math.cos(self.yaw), y - shift * math.sin(self.yaw))


@dataclass(frozen=True)
class LidBoxSpec:
    """A static open box whose lid turns on a revolute hinge along the top of its back wall."""

    name: str  # the box's name; the lid's joint is `name` + "_lid"
    position: tuple[float, float]
    yaw: float
    inner_size: tuple[float, float]
    wall_height: float
    limits: tuple[float, float]  # radians, 0 = closed
    friction: float  # N m
    damping: float
    lid_mass: float
    handle_size: tuple[float, float, float]  # a fin standing on the lid near its front edge (x along the lid)
    handle_inset: float  # m: from the lid's front edge to the handle's centre
    color: str

    @property
    def joint_range(self) -> tuple[float, float]:
        return self.limits

    @property
    def outer_size(self) -> tuple[float, float]:
        return (self.inner_size[0] + 2 * WALL, self.inner_size[1] + 2 * WALL)

    @property
    def footprint_radius(self) -> float:
        ox, oy = self.outer_size
        return math.hypot(ox / 2 + LID_LIP, oy / 2)

    def footprint_centre(self, position: tuple[float, float] | None = None) -> tuple[float, float]:
        return self.position if position is None else position


def _limits(r: _Fields, raw: dict, where: str, default: tuple[float, float], hi: float, unit: str
            ) -> tuple[float, float]:
    low, high = r.vector(raw, "limits", where, 2, default=default)
    if not 0.0 <= low < high <= hi:
        raise r.fail(f"{where}.limits", f"[{low:g}, {high:g}] must satisfy 0 <= low < high <= {hi:g} {unit}")
    return (low, high)


def _size(r: _Fields, raw: dict, key: str, where: str, length: int, default: tuple) -> tuple[float, ...]:
    size = r.vector(raw, key, where, length, default=default, positive=True)
    if max(size) > MAX_FIXTURE_SIZE:
        raise r.fail(f"{where}.{key}", f"{list(size)} is larger than the table area allows (max "
                                        f"{MAX_FIXTURE_SIZE} m)")
    return size


def _name(r: _Fields, raw: dict, where: str) -> str:
    name = r.string(raw, "name", where)
    if not name.replace("_", "").isalnum():
        raise r.fail(f"{where}.name", f"{name!r} must be letters, digits and underscores")
    return name


def parse_drawer(r: _Fields, raw: Any, index: int, colors: tuple[str, ...]) -> DrawerSpec:
    where = f"drawers[{index}]"
    if not isinstance(raw, dict):
        raise r.fail(where, "expected a table ([[drawers]])")
    r.only(raw, where, {"name", "position", "yaw", "size", "limits", "friction", "damping", "drawer_mass",
                        "handle_position", "handle_size", "color"})
    size = _size(r, raw, "size", where, 3, (0.18, 0.2, 0.1))
    if min(size) < 0.06:
        raise r.fail(f"{where}.size", f"{list(size)}: every extent must be at least 0.06 m (room for a tray)")
    limits = _limits(r, raw, where, (0.0, 0.12), size[0] - 2 * WALL, "m (the cabinet's depth less its walls)")
    handle_size = _size(r, raw, "handle_size", where, 3, (0.05, 0.02, 0.02))
    handle = r.vector(raw, "handle_position", where, 3, default=(-handle_size[0] / 2, 0.0, 0.0))
    if handle[0] + handle_size[0] / 2 > 1e-9:
        raise r.fail(f"{where}.handle_position", f"x = {handle[0]:g} puts the handle inside the drawer; it must "
                                                 f"stand out of the front (x <= -handle_size[0] / 2 = "
                                                 f"{-handle_size[0] / 2:g})")
    front_half = (size[1] / 2 - 2 * WALL, size[2] / 2 - 1.5 * WALL)
    if abs(handle[1]) > front_half[0] or abs(handle[2]) > front_half[1]:
        raise r.fail(f"{where}.handle_position", f"[{handle[1]:g}, {handle[2]:g}] (y, z) is off the drawer's "
                                                 f"front panel (|y| <= {front_half[0]:g}, |z| <= {front_half[1]:g})")
    return DrawerSpec(
        name=_name(r, raw, where), position=r.vector(raw, "position", where, 2),  # type: ignore[arg-type]
        yaw=r.number(raw, "yaw", where, default=0.0), size=size, limits=limits,  # type: ignore[arg-type]
        friction=r.number(raw, "friction", where, default=2.0, positive=True),
        damping=r.number(raw, "damping", where, default=5.0, positive=True),
        drawer_mass=r.number(raw, "drawer_mass", where, default=0.4, positive=True),
        handle_position=handle, handle_size=handle_size,  # type: ignore[arg-type]
        color=r.string(raw, "color", where, default="white", choices=colors),
    )


def parse_lid_box(r: _Fields, raw: Any, index: int, colors: tuple[str, ...]) -> LidBoxSpec:
    where = f"lid_boxes[{index}]"
    if not isinstance(raw, dict):
        raise r.fail(where, "expected a table ([[lid_boxes]])")
    r.only(raw, where, {"name", "position", "yaw", "inner_size", "wall_height", "limits", "friction", "damping",
                        "lid_mass", "handle_size", "handle_inset", "color"})
    inner = _size(r, raw, "inner_size", where, 2, (0.12, 0.12))
    handle_size = _size(r, raw, "handle_size", where, 3, (0.05, 0.02, 0.03))
    inset = r.number(raw, "handle_inset", where, default=0.035, positive=True)
    lid_length = inner[0] + 2 * WALL + LID_LIP
    if not handle_size[0] / 2 <= inset <= lid_length - handle_size[0] / 2:
        raise r.fail(f"{where}.handle_inset", f"{inset:g} puts the handle off the lid; allowed "
                                              f"{handle_size[0] / 2:g} .. {lid_length - handle_size[0] / 2:g} m")
    if handle_size[1] > MAX_WIDTH_GRASP:
        raise r.fail(f"{where}.handle_size", f"a handle {handle_size[1]:g} m wide cannot be grasped (the fingers "
                                             f"open {MAX_WIDTH_GRASP:g} m)")
    return LidBoxSpec(
        name=_name(r, raw, where), position=r.vector(raw, "position", where, 2),  # type: ignore[arg-type]
        yaw=r.number(raw, "yaw", where, default=0.0), inner_size=inner,  # type: ignore[arg-type]
        wall_height=r.number(raw, "wall_height", where, default=0.06, positive=True),
        limits=_limits(r, raw, where, (0.0, 1.9), math.pi, "rad"),
        friction=r.number(raw, "friction", where, default=0.02, positive=True),
        damping=r.number(raw, "damping", where, default=0.05, positive=True),
        lid_mass=r.number(raw, "lid_mass", where, default=0.1, positive=True),
        handle_size=handle_size, handle_inset=inset,  # type: ignore[arg-type]
        color=r.string(raw, "color", where, default="brown", choices=colors),
    )
