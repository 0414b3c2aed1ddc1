"""The physics world: a scene built in PyBullet with the Panda, stepping, snapshots and observations.

Everything outside `rvlab.sim` sees the world only through plain-data observations and the validated
robot API, never the pybullet module or client (its functions read and write files).
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass
from typing import Any, Callable

import pybullet as pb
import pybullet_data

from rvlab.sim.fixture_build import FixtureSet
from rvlab.sim.panda import ControlState, Panda
from rvlab.sim.scene import COLORS, BoxSpec, ObjectSpec, SceneSpec, load_scene

DT = 1.0 / 240.0
SETTLE_STEPS = 30
SOLVER_ITERATIONS = 20  # 10 is faster but a four-cube tower then topples; 20 holds it
SOLVER_RESIDUAL = 1e-5  # early exit once contacts are resolved (default 1e-7): ~1.5x faster, same accuracy
# Objects at rest sleep: pybullet then skips their contacts and integration. Resting cubes were about half the
# physics cost, and awake they creep (~0.1 mm/s under the early-exit solver). An object falls asleep after 2 s
# with a squared speed below SLEEP_THRESHOLD ((m/s)^2 + (rad/s)^2; resting contact jitter is ~2e-4) and wakes
# when anything awake touches it or its island (the fingers, a falling cube, the cube it stands on).
SLEEP_THRESHOLD = 1e-3

Listener = Callable[["World"], None]


@dataclass
class WorldSnapshot:
    """A saved world: pybullet's in-memory state plus the controller state pybullet does not keep."""

    state_id: int
    control: ControlState
    steps: int


class World:
    def __init__(self, scene: SceneSpec | str = "tabletop", seed: int | None = None, speed: float = 1.0,
                 realtime: float = 0.0) -> None:
        self.scene = load_scene(scene, seed) if isinstance(scene, str) else scene
        self.realtime = realtime
        self.client = pb.connect(pb.DIRECT)
        pb.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=self.client)
        pb.setGravity(0, 0, -9.81, physicsClientId=self.client)
        pb.setPhysicsEngineParameter(fixedTimeStep=DT, numSolverIterations=SOLVER_ITERATIONS, numSubSteps=0,
                                     solverResidualThreshold=SOLVER_RESIDUAL,
                                     # sorted contact pairs: unsorted, the solver's order depends on the
                                     # broadphase's history, and a restored world stepped differently
                                     deterministicOverlappingPairs=1, physicsClientId=self.client)
        self.steps = 0
        self._listeners: list[tuple[Listener, int]] = []
        self._pace_origin: tuple[float, int] | None = None
        self.plane = pb.loadURDF("plane.urdf", physicsClientId=self.client)
        pb.changeDynamics(self.plane, -1, lateralFriction=self.scene.table_friction, physicsClientId=self.client)
        self.panda = Panda(self.client, self.scene.base_position, DT, self.step, speed=speed)
        self.bodies: dict[str, int] = {o.name: self._make_object(o) for o in self.scene.objects}
        self.box_body = self._make_box(self.scene.box) if self.scene.box is not None else None
        # Drawers and lidded boxes (rvlab.sim.fixture_build): built only when the scene has them, after every
        # other body, so a scene without them is built and stepped exactly as before.
        self.fixtures = (FixtureSet(self.client, self.scene.drawers, self.scene.lid_boxes, COLORS)
                         if self.scene.fixtures else None)
        self._body_names = {b: n for n, b in self.bodies.items()}
        if self.fixtures is not None:  # holding a handle: `holding` names the drawer or the box
            self._body_names.update({f.body: n for n, f in self.fixtures.items.items()})
        self._settle()
        self._initial = self.snapshot()
        self._start: WorldSnapshot | None = None  # a task's declared start (rvlab.sim.start_state), else None

    # --- building ----------------------------------------------------------------------------------------

    def _make_object(self, spec: ObjectSpec) -> int:
        c = self.client
        if spec.shape == "box":
            half = [s / 2 for s in spec.size]
            col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=c)
            vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=spec.rgba, physicsClientId=c)
        else:
            col = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=spec.size[0] / 2, height=spec.size[2],
                                          physicsClientId=c)
            vis = pb.createVisualShape(pb.GEOM_CYLINDER, radius=spec.size[0] / 2, length=spec.size[2],
                                       rgbaColor=spec.rgba, physicsClientId=c)
        orn = pb.getQuaternionFromEuler([0, 0, spec.yaw])
        body = pb.createMultiBody(spec.mass, col, vis, [spec.position[0], spec.position[1], spec.size[2] / 2], orn,
                                  physicsClientId=c)
        # A box resists spinning and rolling through its four separated contact points; pybullet's torsional
        # and rolling friction on top cost a third of the resting physics and add nothing. A cylinder keeps them.
        spinning, rolling = (0.0, 0.0) if spec.shape == "box" else (0.001, 0.0001)
        pb.changeDynamics(body, -1, lateralFriction=spec.friction, spinningFriction=spinning, rollingFriction=rolling,
                          restitution=0.0, activationState=pb.ACTIVATION_STATE_ENABLE_SLEEPING,
                          sleepThreshold=SLEEP_THRESHOLD, physicsClientId=c)
        return body

    def _make_box(self, box: BoxSpec) -> int:
        """An open container: a floor and four walls as one static compound body with real collision."""
        c = self.client
        ix, iy = box.inner_size
        t, h, f = box.wall_thickness, box.wall_height, box.floor_thickness
        ox, oy = ix / 2 + t, iy / 2 + t
        parts = [  # (half extents, centre offset)
            ([ox, oy, f / 2], [0, 0, f / 2]),
            ([t / 2, oy, h / 2], [ix / 2 + t / 2, 0, h / 2]),
            ([t / 2, oy, h / 2], [-(ix / 2 + t / 2), 0, h / 2]),
            ([ix / 2, t / 2, h / 2], [0, iy / 2 + t / 2, h / 2]),
            ([ix / 2, t / 2, h / 2], [0, -(iy / 2 + t / 2), h / 2]),
        ]
        col = pb.createCollisionShapeArray([pb.GEOM_BOX] * 5, halfExtents=[p[0] for p in parts],
                                           collisionFramePositions=[p[1] for p in parts], physicsClientId=c)
        vis = pb.createVisualShapeArray([pb.GEOM_BOX] * 5, halfExtents=[p[0] for p in parts],
                                        visualFramePositions=[p[1] for p in parts],
                                        rgbaColors=[COLORS[box.color]] * 5, physicsClientId=c)
        body = pb.createMultiBody(0, col, vis, [box.position[0], box.position[1], 0.0], physicsClientId=c)
        pb.changeDynamics(body, -1, lateralFriction=0.8, physicsClientId=c)
        return body

    # --- stepping ----------------------------------------------------------------------------------------

    @property
    def sim_time(self) -> float:
        return self.steps * DT

    def add_listener(self, fn: Listener, every_s: float = 0.05) -> Callable[[], None]:
        """Call `fn(world)` every `every_s` simulated seconds while stepping; returns a remover."""
        entry = (fn, max(1, round(every_s / DT)))
        self._listeners.append(entry)
        return lambda: self._listeners.remove(entry) if entry in self._listeners else None

    def step(self, n: int = 1) -> None:
        if not self._listeners and self.realtime <= 0:  # the common case (benchmarks, headless): just step
            for _ in range(n):
                pb.stepSimulation(physicsClientId=self.client)
            self.steps += n
            return
        for _ in range(n):
            pb.stepSimulation(physicsClientId=self.client)
            self.steps += 1
            for fn, every in self._listeners:
                if self.steps % every == 0:
                    fn(self)
            if self.realtime > 0:
                self._pace()

    def _pace(self) -> None:
        now = time.perf_counter()
        if self._pace_origin is None:
            self._pace_origin = (now, self.steps)
        origin_wall, origin_steps = self._pace_origin
        ahead = (self.steps - origin_steps) * DT / self.realtime - (now - origin_wall)
        if ahead > 0.002:
            time.sleep(ahead)
        elif ahead < -0.25:  # fell behind (e.g. paused): re-anchor instead of racing to catch up
            self._pace_origin = (now, self.steps)

    # --- state -------------------------------------------------------------------------------------------

    def snapshot(self) -> WorldSnapshot:
        return WorldSnapshot(pb.saveState(physicsClientId=self.client), copy.deepcopy(self.panda.control), self.steps)

    def restore(self, snap: WorldSnapshot) -> None:
        """Back to `snap` bit-for-bit, with every object awake.

        pybullet restores poses, velocities and contacts but not the sleep bookkeeping (Bullet's multibody awake
        flag and timer, each collider's activation state, and a sleeping collider's bounding box, which stays
        where the object slept; Bullet issue 3993): fingers could pass through an object whose bounding box is
        still elsewhere, and an object could stay asleep in mid-air. Sleep disabled for two throw-away steps
        (each undone by restoring again) rebuilds that state: all awake, timers at zero, boxes in place.
        What rests falls asleep again 2 s later. Bullet keeps some further state a restore cannot reset, so
        after different histories the same skill's results can differ by tens of micrometres (measured in
        tests/test_sim_sleep.py); without sleeping they were bit-identical."""
        self.panda.control = copy.deepcopy(snap.control)
        self._restore_sleepless(snap)
        for _ in range(2):
            pb.stepSimulation(physicsClientId=self.client)
            self._restore_sleepless(snap)
        self._set_activation_all(pb.ACTIVATION_STATE_ENABLE_SLEEPING)
        self.steps = snap.steps
        self._pace_origin = None

    def _restore_sleepless(self, snap: WorldSnapshot) -> None:
        """Restore with sleep disabled: a step in that state wakes a body and zeroes its sleep timer (pybullet's
        WAKE_UP does not reliably do either for a multibody)."""
        pb.restoreState(stateId=snap.state_id, physicsClientId=self.client)
        self.panda.apply_control()
        self._set_activation_all(pb.ACTIVATION_STATE_DISABLE_SLEEPING)

    def _set_activation_all(self, state: int) -> None:
        for body in self.bodies.values():
            pb.changeDynamics(body, -1, activationState=state, physicsClientId=self.client)
        if self.fixtures is not None:  # a drawer restored asleep would keep a stale bounding box too
            for fixture in self.fixtures.items.values():
                pb.changeDynamics(fixture.body, -1, activationState=state, physicsClientId=self.client)

    def _settle(self) -> None:
        """Let a fresh layout settle, then put what rests to sleep at once rather than after the 2 s timeout
        (a new layout is at rest by construction; sleeping objects wake on contact)."""
        self.step(SETTLE_STEPS - 2)
        for body in self.bodies.values():
            lin, ang = pb.getBaseVelocity(body, physicsClientId=self.client)
            if sum(v * v for v in (*lin, *ang)) < SLEEP_THRESHOLD:
                pb.changeDynamics(body, -1, activationState=pb.ACTIVATION_STATE_SLEEP, physicsClientId=self.client)
        self.step(2)  # the colliders follow the bodies' flags over two steps

    def relayout(self, seed: int | None) -> None:
        """Move the objects to the scene's layout for `seed` (fixed layout for None) without rebuilding the world;
        the result becomes the new initial state for `reset()`."""
        from rvlab.sim.scene import load_scene, randomize

        spec = load_scene(self.scene.path) if seed is None else randomize(load_scene(self.scene.path), seed)
        self.restore(self._initial)
        for obj in spec.objects:
            orn = pb.getQuaternionFromEuler([0, 0, obj.yaw])
            pb.resetBasePositionAndOrientation(self.bodies[obj.name], [obj.position[0], obj.position[1],
                                                                       obj.size[2] / 2], orn, physicsClientId=self.client)
            pb.resetBaseVelocity(self.bodies[obj.name], [0, 0, 0], [0, 0, 0], physicsClientId=self.client)
        if spec.box is not None and self.box_body is not None:
            pb.resetBasePositionAndOrientation(self.box_body, [spec.box.position[0], spec.box.position[1], 0.0],
                                              [0, 0, 0, 1], physicsClientId=self.client)
        if self.fixtures is not None:
            self.fixtures.place(spec.drawers, spec.lid_boxes)
        self.clear_start()
        self.scene = spec
        self.panda.reset()
        self._settle()
        old = self._initial
        self._initial = self.snapshot()
        pb.removeState(old.state_id, physicsClientId=self.client)

    def discard(self, snap: WorldSnapshot) -> None:
        if snap is not self._initial and snap is not self._start:
            pb.removeState(snap.state_id, physicsClientId=self.client)

    def reset(self) -> None:
        """Back to the scene's initial state (as loaded, after settling), or to the task's start while one is
        kept (`keep_as_start`)."""
        self.restore(self._start or self._initial)

    def keep_as_start(self) -> None:
        """Make the state now what `reset` restores, until `clear_start`: a task's start that the arm brought
        about (rvlab.sim.start_state), never one set by hand."""
        old, self._start = self._start, self.snapshot()
        if old is not None:
            pb.removeState(old.state_id, physicsClientId=self.client)

    def clear_start(self) -> None:
        """`reset` restores the scene's initial state again (the task with a start is over)."""
        old, self._start = self._start, None
        if old is not None:
            pb.removeState(old.state_id, physicsClientId=self.client)

    def close(self) -> None:
        self.panda.close()
        if pb.isConnected(self.client):
            pb.disconnect(self.client)

    def __enter__(self) -> "World":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- observation -------------------------------------------------------------------------------------

    @property
    def object_names(self) -> list[str]:
        return list(self.bodies)

    @property
    def all_names(self) -> list[str]:
        """What `list_objects()` returns: movable objects, then the box."""
        return self.object_names + ([self.scene.box.name] if self.scene.box is not None else [])

    def object_pose(self, name: str) -> tuple[list[float], float]:
        if self.scene.box is not None and name == self.scene.box.name:
            return self.box_position(), 0.0
        pos, orn = pb.getBasePositionAndOrientation(self.bodies[name], physicsClientId=self.client)
        return list(pos), pb.getEulerFromQuaternion(orn)[2]

    def box_position(self) -> list[float]:
        box = self.scene.box
        assert box is not None
        return [box.position[0], box.position[1], box.floor_thickness]

    def held_object(self) -> str | None:
        body = self.panda.held_body()
        return self._body_names.get(body) if body is not None else None

    def observation(self) -> dict[str, Any]:
        ee, _ = self.panda.ee_pose()
        objects = {}
        for spec in self.scene.objects:
            pos, yaw = self.object_pose(spec.name)
            objects[spec.name] = {"position": [round(v, 6) for v in pos], "yaw": round(yaw, 5),
                                  "size": list(spec.size), "color": spec.color, "shape": spec.shape}
        box = self.scene.box
        return {
            "ee_position": [round(v, 6) for v in ee],
            "gripper_width": round(self.panda.gripper_width(), 6),
            "joint_positions": [round(v, 6) for v in self.panda.q()],
            "holding": self.held_object(),
            "objects": objects,
            "box": None if box is None else {"position": self.box_position(),
                                              "size": [*box.inner_size, box.wall_height]},
            "sim_time_s": round(self.sim_time, 4),
            # joint states of drawers and lids: only in a scene that has them (old observations unchanged)
            **({"articulated": self.fixtures.observation()} if self.fixtures is not None else {}),
        }

    def exact_state(self) -> list[float]:
        """Every body's position, orientation and velocities, unrounded (for bit-for-bit comparisons)."""
        out: list[float] = []
        for body in list(self.bodies.values()):
            pos, orn = pb.getBasePositionAndOrientation(body, physicsClientId=self.client)
            lin, ang = pb.getBaseVelocity(body, physicsClientId=self.client)
            out += [*pos, *orn, *lin, *ang]
        for s in pb.getJointStates(self.panda.body, list(range(pb.getNumJoints(self.panda.body, physicsClientId=self.client))),
                                   physicsClientId=self.client):
            out += [s[0], s[1]]
        if self.fixtures is not None:
            out += self.fixtures.exact_state()
        return out


def yaw_distance(a: float, b: float) -> float:
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)
