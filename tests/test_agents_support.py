"""Shared helpers for the agents' tests (no tests here): scene observations, a kinematic fake robot that
runs skill code without pybullet, a scripted-answer fake backend and a tiny JSON-schema checker."""

from __future__ import annotations

import builtins
import copy
import math
from typing import Any

from rvlab.agents.llm.base import LLMResponse, Message
from rvlab.config import Settings

DEFAULT_CUBES = [("cube_red", "red", 0.45, -0.20), ("cube_green", "green", 0.55, -0.10),
                 ("cube_blue", "blue", 0.45, 0.00), ("cube_yellow", "yellow", 0.60, 0.08)]
SIX_CUBES = [("cube_red", "red", 0.40, -0.25), ("cube_green", "green", 0.50, -0.25), ("cube_blue", "blue", 0.60, -0.25),
             ("cube_yellow", "yellow", 0.40, 0.25), ("cube_purple", "purple", 0.50, 0.25),
             ("cube_orange", "orange", 0.60, 0.25)]
BOX = {"position": [0.5, 0.27, 0.006], "size": [0.13, 0.13, 0.06]}


def cube(x: float, y: float, z: float = 0.025, color: str = "red", yaw: float = 0.0, size: float = 0.05) -> dict[str, Any]:
    return {"position": [x, y, z], "yaw": yaw, "size": [size, size, size], "color": color, "shape": "box"}


def scene(cubes=DEFAULT_CUBES, box: dict | None = BOX) -> dict[str, Any]:
    return {"ee_position": [0.307, 0.0, 0.485], "gripper_width": 0.08, "joint_positions": [0.0] * 7, "holding": None,
            "objects": {n: cube(x, y, color=c) for n, c, x, y in cubes},
            "box": copy.deepcopy(box), "sim_time_s": 0.0}


def moved(obs: dict[str, Any], **positions: list[float]) -> dict[str, Any]:
    out = copy.deepcopy(obs)
    for name, pos in positions.items():
        out["objects"][name]["position"] = list(pos)
    return out


def scripted_settings(faults: str = "") -> Settings:
    s = Settings()
    s.llm.backend = "scripted"
    s.llm.scripted_faults = faults
    return s


class FakeLLM:
    """Answers each role from a list of canned replies (the last one repeats); records the prompts."""

    name = "fake"

    def __init__(self, replies: dict[str, list[str]]) -> None:
        self.replies = {k: list(v) for k, v in replies.items()}
        self.prompts: list[tuple[str, str, Any]] = []
        self.temperatures: list[float] = []

    def describe(self) -> str:
        return "fake test backend"

    def complete(self, role: str, messages: list[Message], *, temperature: float, max_tokens: int, model: str,
                 json_schema: dict | None = None, on_token=None) -> LLMResponse:
        self.prompts.append((role, "\n".join(m.content for m in messages), json_schema))
        self.temperatures.append(temperature)
        queue = self.replies[role]
        text = queue.pop(0) if len(queue) > 1 else queue[0]
        return LLMResponse(text=text, prompt_tokens=10, completion_tokens=5, latency_s=0.0, model="fake", backend="fake")


class FakeRobot:
    """Kinematic stand-in for RobotAPI: moves are exact, a closed gripper holds the object at its centre."""

    def __init__(self, obs: dict[str, Any]) -> None:
        self.obs = copy.deepcopy(obs)
        self.logs: list[str] = []
        self.held: str | None = None

    def _check(self, name: str) -> str:
        if name not in self.obs["objects"]:
            raise ValueError(f"unknown object {name!r}; objects are {', '.join(self.obs['objects'])}")
        return name

    def get_observation(self) -> dict[str, Any]:
        out = copy.deepcopy(self.obs)
        out["holding"] = self.held
        return out

    def get_object_position(self, name: str) -> list[float]:
        return list(self.obs["objects"][self._check(name)]["position"])

    def get_object_pose(self, name: str) -> dict[str, Any]:
        o = self.obs["objects"][self._check(name)]
        return {"position": list(o["position"]), "yaw": o["yaw"]}

    def get_box_position(self) -> list[float]:
        return list(self.obs["box"]["position"])

    def list_objects(self) -> list[str]:
        return list(self.obs["objects"]) + (["box"] if self.obs.get("box") else [])

    def get_ee_position(self) -> list[float]:
        return list(self.obs["ee_position"])

    def get_gripper_width(self) -> float:
        return 0.05 if self.held else 0.08

    def move_ee(self, target_xyz, pos_tolerance=0.02, timeout_s=10.0, yaw=None) -> bool:
        self.obs["ee_position"] = [float(v) for v in target_xyz]
        if self.held:
            self.obs["objects"][self.held]["position"] = list(self.obs["ee_position"])
        return True

    def open_gripper(self, width=0.08, steps=120) -> None:
        self.held = None

    def close_gripper(self, steps=200) -> bool:
        ee = self.obs["ee_position"]
        for name, o in self.obs["objects"].items():
            if math.dist(o["position"], ee) < 0.01:
                self.held = name
                return True
        return False

    def wait(self, steps=30) -> None:
        pass

    def log(self, msg: Any = "") -> None:
        self.logs.append(str(msg))


class FakeSkills:
    """`skills` for skill code: a kinematic pick_and_place_cube plus stored sources run in-process (tests
    only run code the scripted backend wrote; real skills always go through the sandbox)."""

    def __init__(self, robot: FakeRobot, sources: dict[str, str] | None = None) -> None:
        self.robot = robot
        self.sources = dict(sources or {})
        self.called: list[str] = []

    def list(self) -> list[str]:
        return ["pick_and_place_cube", *self.sources]

    def has(self, name: str) -> bool:
        return name in self.list()

    def call(self, name: str, **kwargs: Any) -> Any:
        self.called.append(name)
        if name == "pick_and_place_cube":
            return self._pick_and_place(**kwargs)
        return run_skill(self.sources[name], self.robot, self, kwargs)

    def _pick_and_place(self, cube_name: str = "cube_red", target_xy=(0.5, 0.0), target_z=None) -> bool:
        o = self.robot.obs["objects"][self.robot._check(cube_name)]
        z = o["size"][2] / 2 if target_z is None else float(target_z)
        o["position"] = [float(target_xy[0]), float(target_xy[1]), z]
        o["yaw"] = 0.0
        return True


def run_skill(code: str, robot: FakeRobot, skills: FakeSkills, kwargs: dict[str, Any] | None = None) -> Any:
    namespace: dict[str, Any] = {"skills": skills, "__builtins__": builtins, "__name__": "skill"}
    exec(compile(code, "<skill>", "exec"), namespace)
    return namespace["run"](robot, **(kwargs or {}))


SEED_SKILL = {"name": "pick_and_place_cube",
              "description": "Pick up a named cube and set it down at target_xy with its centre at height target_z "
                             "(None: resting on the table).",
              "params": {"cube_name": "cube_red", "target_xy": [0.5, 0.0], "target_z": None}}


def schema_errors(value: Any, schema: dict[str, Any], path: str = "$") -> list[str]:
    """The subset of JSON Schema the agents' schemas use: type, properties, required, additionalProperties,
    items, minItems, maxItems, enum, anyOf, minimum, maximum."""
    if "anyOf" in schema:
        options = [schema_errors(value, s, path) for s in schema["anyOf"]]
        return [] if any(not o for o in options) else [f"{path}: matches no anyOf option ({min(options, key=len)})"]
    errors: list[str] = []
    kind = schema.get("type")
    types = {"object": dict, "array": list, "string": str, "boolean": bool, "integer": int, "number": (int, float)}
    if kind and (not isinstance(value, types[kind]) or (kind in ("integer", "number") and isinstance(value, bool))):
        return [f"{path}: expected {kind}, got {type(value).__name__}"]
    if "enum" in schema and value not in schema["enum"]:
        errors.append(f"{path}: {value!r} not in {schema['enum']}")
    if kind == "object":
        for key in schema.get("required", []):
            if key not in value:
                errors.append(f"{path}: missing {key}")
        for key, item in value.items():
            if key in schema.get("properties", {}):
                errors += schema_errors(item, schema["properties"][key], f"{path}.{key}")
            elif schema.get("additionalProperties") is False:
                errors.append(f"{path}: unexpected {key}")
    if kind == "array":
        if len(value) < schema.get("minItems", 0) or len(value) > schema.get("maxItems", 10**9):
            errors.append(f"{path}: length {len(value)}")
        for i, item in enumerate(value):
            errors += schema_errors(item, schema.get("items", {}), f"{path}[{i}]")
    if kind in ("integer", "number"):
        if "minimum" in schema and value < schema["minimum"] or "maximum" in schema and value > schema["maximum"]:
            errors.append(f"{path}: {value} out of range")
    return errors
