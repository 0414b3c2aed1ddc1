"""A scene's observation before anything moved, built from its spec without physics.

Why: the solver, the goal generator and the planner benchmark judge thousands of goals on seeded layouts; a
pybullet world per layout costs a second, while the spec already says where everything rests (objects on the
table at their layout's xy and yaw, the box's floor at its floor thickness), which is what a settled world's
`observation()` reports to within a fraction of a millimetre. Same shape as `World.observation()`
(docs/ARCHITECTURE.md, Observation), with the robot's fields at rest values.
"""

from __future__ import annotations

import copy
from typing import Any, Mapping, Sequence

from rvlab.goals.fixture_table import fixture_table
from rvlab.sim.scene import SceneSpec, load_scene

__all__ = ["moved_to", "scene_observation", "seeded_observation"]


def scene_observation(spec: SceneSpec) -> dict[str, Any]:
    objects = {o.name: {"position": [o.position[0], o.position[1], o.size[2] / 2], "yaw": round(o.yaw, 5),
                        "size": list(o.size), "color": o.color, "shape": o.shape} for o in spec.objects}
    box = spec.box
    return {"ee_position": [0.3, 0.0, 0.4], "gripper_width": 0.08, "joint_positions": [0.0] * 7, "holding": None,
            "objects": objects,
            "box": None if box is None else {"position": [box.position[0], box.position[1], box.floor_thickness],
                                              "size": [*box.inner_size, box.wall_height]},
            "sim_time_s": 0.0,
            **({"articulated": fixture_table(spec.drawers, spec.lid_boxes)} if spec.fixtures else {})}


def seeded_observation(scene: str, seed: int | None) -> dict[str, Any]:
    """The observation of `scene` (a name under scenes/) laid out by `seed` (its fixed layout with None)."""
    return scene_observation(load_scene(scene, seed=seed))


def moved_to(obs: Mapping[str, Any], targets: Mapping[str, Sequence[float]]) -> dict[str, Any]:
    """`obs` with each named object's centre at its target, set down square to the axes (yaw 0, as the seed skill
    sets objects down) and released: the cheap predicted final state the goal's checks are judged on."""
    out = copy.deepcopy(dict(obs))
    for name, target in targets.items():
        out["objects"][name]["position"] = [float(v) for v in target]
        out["objects"][name]["yaw"] = 0.0
    out["holding"] = None
    return out
