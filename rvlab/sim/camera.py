"""Camera images of the world from observations, for the lab's live view.

The renderer owns a private, never-stepped copy of the scene and poses it from an observation dict, so the
lab can draw frames at its own pace from `Frame` events without touching the physics world (which runs in
another thread).
"""

from __future__ import annotations

import numpy as np
import pybullet as pb
import pybullet_data

from rvlab.sim.fixture_build import FixtureSet
from rvlab.sim.kinematics import ARM_JOINTS, FINGER_JOINTS
from rvlab.sim.scene import COLORS, SceneSpec, load_scene


class SceneRenderer:
    def __init__(self, scene: SceneSpec | str = "tabletop") -> None:
        self.scene = load_scene(scene) if isinstance(scene, str) else scene
        self.client = pb.connect(pb.DIRECT)
        c = self.client
        pb.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=c)
        pb.loadURDF("plane.urdf", physicsClientId=c)
        self.robot = pb.loadURDF("franka_panda/panda.urdf", list(self.scene.base_position), useFixedBase=True,
                                 physicsClientId=c)
        self.bodies: dict[str, int] = {}
        for obj in self.scene.objects:
            if obj.shape == "box":
                vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=[s / 2 for s in obj.size], rgbaColor=obj.rgba,
                                           physicsClientId=c)
            else:
                vis = pb.createVisualShape(pb.GEOM_CYLINDER, radius=obj.size[0] / 2, length=obj.size[2],
                                           rgbaColor=obj.rgba, physicsClientId=c)
            self.bodies[obj.name] = pb.createMultiBody(0, -1, vis, [obj.position[0], obj.position[1], obj.size[2] / 2],
                                                       physicsClientId=c)
        box = self.scene.box
        if box is not None:
            ix, iy = box.inner_size
            t, h = box.wall_thickness, box.wall_height
            parts = [([ix / 2 + t, iy / 2 + t, 0.003], [0, 0, 0.003]),
                     ([t / 2, iy / 2 + t, h / 2], [ix / 2 + t / 2, 0, h / 2]),
                     ([t / 2, iy / 2 + t, h / 2], [-(ix / 2 + t / 2), 0, h / 2]),
                     ([ix / 2, t / 2, h / 2], [0, iy / 2 + t / 2, h / 2]),
                     ([ix / 2, t / 2, h / 2], [0, -(iy / 2 + t / 2), h / 2])]
            vis = pb.createVisualShapeArray([pb.GEOM_BOX] * 5, halfExtents=[p[0] for p in parts],
                                            visualFramePositions=[p[1] for p in parts],
                                            rgbaColors=[COLORS[box.color]] * 5, physicsClientId=c)
            pb.createMultiBody(0, -1, vis, [box.position[0], box.position[1], 0.0], physicsClientId=c)
        # drawers and lids, posed from the observation's joint states (this copy is never stepped)
        self.fixtures = (FixtureSet(c, self.scene.drawers, self.scene.lid_boxes, COLORS)
                         if self.scene.fixtures else None)
        self.view = pb.computeViewMatrix(cameraEyePosition=[1.2, 0.0, 0.62], cameraTargetPosition=[0.38, 0.0, 0.22],
                                         cameraUpVector=[0, 0, 1], physicsClientId=c)

    def pose(self, observation: dict) -> None:
        c = self.client
        for j, q in zip(ARM_JOINTS, observation.get("joint_positions", [])):
            pb.resetJointState(self.robot, j, float(q), physicsClientId=c)
        half = float(observation.get("gripper_width", 0.08)) / 2
        for f in FINGER_JOINTS:
            pb.resetJointState(self.robot, f, half, physicsClientId=c)
        for name, obj in observation.get("objects", {}).items():
            if name in self.bodies:
                orn = pb.getQuaternionFromEuler([0, 0, float(obj.get("yaw", 0.0))])
                pb.resetBasePositionAndOrientation(self.bodies[name], obj["position"], orn, physicsClientId=c)
        if self.fixtures is not None:
            for name, joint in (observation.get("articulated") or {}).items():
                if name in self.fixtures.items:
                    pb.resetJointState(self.fixtures.items[name].body, 0, float(joint["joint_position"]),
                                       physicsClientId=c)

    def render(self, observation: dict, width: int = 96, height: int = 64) -> np.ndarray:
        """An RGB image (height, width, 3) uint8 of the posed scene, tiny software renderer (no GPU)."""
        self.pose(observation)
        proj = pb.computeProjectionMatrixFOV(fov=50, aspect=width / height, nearVal=0.05, farVal=5.0,
                                             physicsClientId=self.client)
        _, _, rgba, _, _ = pb.getCameraImage(width, height, self.view, proj, renderer=pb.ER_TINY_RENDERER,
                                             shadow=0, physicsClientId=self.client)
        return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3]

    def close(self) -> None:
        if pb.isConnected(self.client):
            pb.disconnect(self.client)
