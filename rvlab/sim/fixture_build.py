"""PyBullet bodies for the articulated fixtures (rvlab.sim.fixtures): generated URDF, their joints' friction,
their observation and the handles' poses.

Why generated URDF rather than `createMultiBody`: URDF carries joint limits, which pybullet then enforces as
real constraints; a multibody made in code has none. The file is written to a temporary directory, loaded and
deleted. Why a velocity motor at zero speed with a force cap: that is pybullet's joint friction (the drawer
stays where it was left and moves only when pushed or pulled harder than `friction`). Nothing here lets a skill
set a joint: `place` (used when the world is built or laid out again) is the only writer of joint values.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pybullet as pb

from rvlab.sim.fixtures import GAP, LID_LIP, WALL, DrawerSpec, LidBoxSpec

SELF_COLLISION = pb.URDF_USE_SELF_COLLISION | pb.URDF_USE_SELF_COLLISION_INCLUDE_PARENT
Part = tuple[tuple[float, float, float], tuple[float, float, float]]  # (size, centre)


def _parts_xml(parts: list[Part], rgba: tuple[float, ...]) -> str:
    out = []
    for size, centre in parts:
        geom = f'<geometry><box size="{size[0]:.6f} {size[1]:.6f} {size[2]:.6f}"/></geometry>'
        origin = f'<origin xyz="{centre[0]:.6f} {centre[1]:.6f} {centre[2]:.6f}"/>'
        colour = " ".join(f"{v:g}" for v in rgba)
        out.append(f"<visual>{origin}{geom}<material name=\"m\"><color rgba=\"{colour}\"/></material></visual>")
        out.append(f"<collision>{origin}{geom}</collision>")
    return "".join(out)


def _urdf(name: str, base: list[Part], moving: list[Part], mass: float, joint: str, origin: tuple[float, ...],
          axis: tuple[float, float, float], limits: tuple[float, float], rgba: tuple[float, ...]) -> str:
    inertia = mass * 0.002  # a small, well-conditioned inertia; the joint leaves the link one degree of freedom
    volumes = [a * b * c for (a, b, c), _ in moving]
    com = [sum(v * centre[i] for v, (_, centre) in zip(volumes, moving)) / sum(volumes) for i in range(3)]
    return (
        f'<?xml version="1.0"?><robot name="{name}">'
        f'<link name="base"><inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>'
        f"</inertial>{_parts_xml(base, rgba)}</link>"
        f'<link name="moving"><inertial><origin xyz="{com[0]:.6f} {com[1]:.6f} {com[2]:.6f}"/>'
        f'<mass value="{mass:g}"/><inertia ixx="{inertia:g}" ixy="0" ixz="0" '
        f'iyy="{inertia:g}" iyz="0" izz="{inertia:g}"/></inertial>{_parts_xml(moving, rgba)}</link>'
        f'<joint name="{name}" type="{joint}"><parent link="base"/><child link="moving"/>'
        f'<origin xyz="{origin[0]:.6f} {origin[1]:.6f} {origin[2]:.6f}"/>'
        f'<axis xyz="{axis[0]:g} {axis[1]:g} {axis[2]:g}"/>'
        f'<limit lower="{limits[0]:g}" upper="{limits[1]:g}" effort="1000" velocity="10"/></joint></robot>')


def drawer_urdf(d: DrawerSpec, rgba: tuple[float, ...]) -> str:
    """The cabinet (base, front open towards local -x) and its tray (the moving link, frame on the front face)."""
    sx, sy, sz = d.size
    w = WALL
    cabinet: list[Part] = [
        ((sx, sy, w), (0, 0, w / 2)), ((sx, sy, w), (0, 0, sz - w / 2)),
        ((sx, w, sz - 2 * w), (0, sy / 2 - w / 2, sz / 2)), ((sx, w, sz - 2 * w), (0, -(sy / 2 - w / 2), sz / 2)),
        ((w, sy - 2 * w, sz - 2 * w), (sx / 2 - w / 2, 0, sz / 2)),
    ]
    length = sx - 2 * w - GAP  # the tray from the front panel's inner face to its back wall's outer face
    half_y = sy / 2 - w - GAP
    z_b = w + GAP / 2 - sz / 2  # the tray's bottom in the drawer frame
    th = d.tray_height
    tray: list[Part] = [
        ((w, 2 * half_y, sz - 2 * w - GAP), (w / 2, 0, 0)),  # the front panel
        ((length, 2 * half_y, w), (w + length / 2, 0, z_b + w / 2)),
        ((w, 2 * half_y, th), (w + length - w / 2, 0, z_b + th / 2)),
        ((length, w, th), (w + length / 2, half_y - w / 2, z_b + th / 2)),
        ((length, w, th), (w + length / 2, -(half_y - w / 2), z_b + th / 2)),
        (d.handle_size, d.handle_position),
    ]
    return _urdf(d.name, cabinet, tray, d.drawer_mass, "prismatic", (-sx / 2, 0, sz / 2), (-1, 0, 0), d.limits,
                 rgba)


def lid_box_urdf(b: LidBoxSpec, rgba: tuple[float, ...]) -> str:
    """The box (base) and its lid (the moving link, frame on the hinge at the top of the back wall)."""
    ox, oy = b.outer_size
    w, h = WALL, b.wall_height
    box: list[Part] = [
        ((ox, oy, w), (0, 0, w / 2)),
        ((w, oy, h), (ox / 2 - w / 2, 0, h / 2)), ((w, oy, h), (-(ox / 2 - w / 2), 0, h / 2)),
        ((ox - 2 * w, w, h), (0, oy / 2 - w / 2, h / 2)), ((ox - 2 * w, w, h), (0, -(oy / 2 - w / 2), h / 2)),
    ]
    lid_len = ox + LID_LIP
    hx, hy, hz = b.handle_size
    lid: list[Part] = [((lid_len, oy, w), (-lid_len / 2, 0, w / 2)), ((hx, hy, hz), lid_handle_local(b))]
    return _urdf(f"{b.name}_lid", box, lid, b.lid_mass, "revolute", (ox / 2, 0, h), (0, 1, 0), b.limits, rgba)


def lid_handle_local(b: LidBoxSpec) -> tuple[float, float, float]:
    """The lid's handle centre in the lid's frame (the hinge): `handle_inset` in from the lid's front edge."""
    lid_len = b.outer_size[0] + LID_LIP
    return (-(lid_len - b.handle_inset), 0.0, WALL + b.handle_size[2] / 2)


@dataclass
class Fixture:
    """One built fixture: its spec, its body, and where its handle sits on the moving link."""

    spec: DrawerSpec | LidBoxSpec
    body: int

    @property
    def kind(self) -> str:
        return "drawer" if isinstance(self.spec, DrawerSpec) else "lid_box"

    @property
    def joint_name(self) -> str:
        return self.spec.name if isinstance(self.spec, DrawerSpec) else f"{self.spec.name}_lid"

    def handle_local(self) -> tuple[float, float, float]:
        """The handle's centre in the moving link's frame (a lid's: the middle of its overhanging lip)."""
        if isinstance(self.spec, DrawerSpec):
            return self.spec.handle_position
        return lid_handle_local(self.spec)


class FixtureSet:
    """The scene's fixtures in one pybullet world."""

    def __init__(self, client: int, drawers: tuple[DrawerSpec, ...], lid_boxes: tuple[LidBoxSpec, ...],
                 colors: dict[str, tuple[float, float, float, float]]) -> None:
        self.client = client
        self.items: dict[str, Fixture] = {}
        with tempfile.TemporaryDirectory(prefix="rvlab-urdf-") as tmp:
            for spec in (*drawers, *lid_boxes):
                text = (drawer_urdf(spec, colors[spec.color]) if isinstance(spec, DrawerSpec)
                        else lid_box_urdf(spec, colors[spec.color]))
                path = Path(tmp) / f"{spec.name}.urdf"
                path.write_text(text)
                # the moving part collides with its own base: the walls stop a lid and the back a drawer even
                # when the arm pushes harder than pybullet's joint limit holds
                body = pb.loadURDF(str(path), [*spec.position, 0.0], pb.getQuaternionFromEuler([0, 0, spec.yaw]),
                                   useFixedBase=True, flags=SELF_COLLISION, physicsClientId=client)
                self.items[spec.name] = Fixture(spec, body)
                self._dynamics(self.items[spec.name])
        self._place_joints()

    def _dynamics(self, f: Fixture) -> None:
        c = self.client
        pb.changeDynamics(f.body, 0, jointDamping=f.spec.damping, lateralFriction=0.8, physicsClientId=c)
        pb.changeDynamics(f.body, -1, lateralFriction=0.8, physicsClientId=c)
        pb.setJointMotorControl2(f.body, 0, pb.VELOCITY_CONTROL, targetVelocity=0.0, force=f.spec.friction,
                                 physicsClientId=c)

    def _place_joints(self) -> None:
        for f in self.items.values():
            pb.resetJointState(f.body, 0, f.spec.limits[0], 0.0, physicsClientId=self.client)

    def place(self, drawers: tuple[DrawerSpec, ...], lid_boxes: tuple[LidBoxSpec, ...]) -> None:
        """Move the fixtures to a new layout with every joint at its closed limit (the world's reset only)."""
        for spec in (*drawers, *lid_boxes):
            f = self.items[spec.name]
            f.spec = spec
            pb.resetBasePositionAndOrientation(f.body, [*spec.position, 0.0],
                                               pb.getQuaternionFromEuler([0, 0, spec.yaw]), physicsClientId=self.client)
        self._place_joints()

    def joint(self, name: str) -> float:
        return float(pb.getJointState(self.items[name].body, 0, physicsClientId=self.client)[0])

    def open_fraction(self, name: str) -> float:
        low, high = self.items[name].spec.limits
        return max(0.0, min(1.0, (self.joint(name) - low) / (high - low)))

    def handle_pose(self, name: str) -> tuple[list[float], float]:
        """The handle's centre in the world and the yaw of the fixture (a drawer's pulls along it)."""
        f = self.items[name]
        state = pb.getLinkState(f.body, 0, computeForwardKinematics=True, physicsClientId=self.client)
        pos, _ = pb.multiplyTransforms(state[4], state[5], f.handle_local(), [0, 0, 0, 1])
        return list(pos), f.spec.yaw

    def hinge(self, name: str) -> list[float] | None:
        """A lid's hinge axis point (world; the axis runs along the box's local y), None for a drawer."""
        f = self.items[name]
        if isinstance(f.spec, DrawerSpec):
            return None
        state = pb.getLinkState(f.body, 0, computeForwardKinematics=True, physicsClientId=self.client)
        return [round(v, 6) for v in state[4]]

    def interior(self, name: str) -> dict[str, Any]:
        """Where a thing put in the fixture lies: the inside's floor centre (world), its size and yaw."""
        f = self.items[name]
        spec = f.spec
        if isinstance(spec, DrawerSpec):
            front, _ = pb.getLinkState(f.body, 0, computeForwardKinematics=True, physicsClientId=self.client)[4:6]
            ix, iy, depth = spec.inner_size
            offset = WALL + ix / 2  # from the front face to the inside's centre, along the drawer's inward x
            cx = front[0] + offset * math.cos(spec.yaw)
            cy = front[1] + offset * math.sin(spec.yaw)
            centre = [cx, cy, spec.floor_z]
        else:
            ix, iy = spec.inner_size
            depth = spec.wall_height - WALL
            centre = [spec.position[0], spec.position[1], WALL]
        return {"center": [round(v, 6) for v in centre], "size": [round(ix, 6), round(iy, 6), round(depth, 6)],
                "yaw": spec.yaw}

    def observation(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for name, f in self.items.items():
            handle, _ = self.handle_pose(name)
            out[name] = {"kind": f.kind, "joint": f.joint_name, "joint_position": round(self.joint(name), 6),
                         "limits": list(f.spec.limits), "open_fraction": round(self.open_fraction(name), 4),
                         "handle": [round(v, 6) for v in handle], "interior": self.interior(name)}
        return out

    def exact_state(self) -> list[float]:
        out: list[float] = []
        for f in self.items.values():
            s = pb.getJointState(f.body, 0, physicsClientId=self.client)
            out += [s[0], s[1]]
        return out
