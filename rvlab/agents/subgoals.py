"""A task's sub-goals as plain data: `SubGoal` (one move: the object, its action and target centre, the call that
does it) and `Decomposition` (the sub-goals, what is left to the skill, the one call of a learned sequence skill
that does them all), with the prompt text the planner is shown (`prompt_text`; recorded prompts depend on it
byte for byte). Made by `rvlab.agents.decompose.decompose`."""

from __future__ import annotations

import ast
import math
import json
from dataclasses import asdict, dataclass, field
from typing import Any, Collection, Mapping, Sequence

from rvlab.agents.run_defaults import parameter_values


Obs = Mapping[str, Any]
SEED_PLACE = "pick_and_place_cube"


@dataclass
class SubGoal:
    index: int
    obj: str
    action: str  # place | stack_on | in_box | out_of_the_way
    target: list[float]  # centre [x, y, z] the object must reach
    support: str | None = None
    text: str = ""
    covered_by: str = SEED_PLACE
    call: str = ""
    checks: list[int] = field(default_factory=list)  # indices of the task's checks that judge this object's move
    seed_call: str = ""  # the same step with the seed skill (what the prompt shows when the steps mix skills)


@dataclass
class JointMove:
    """A fixture's joint carried by its handle: `travel` from where it is (metres along a drawer's pull
    direction, radians about a lid's hinge; + opens), computed by the check's predicate (`travel`)."""
    fixture: str
    kind: str  # drawer | lid_box
    travel: float
    text: str = ""
    when: str = ""  # before | after the placement sub-goals ("" in a task without any)
    call: str = ""  # a learned skill's call that makes the move ("" when the library has none)


JOINT_KEYWORDS = ("fixture", "travel")  # run()'s parameters for one joint move: which fixture, how far


@dataclass
class PushMove:
    """An object too wide for the open fingers, pushed along the table until its centre is at `target_xy`
    (the solver's target for it: no pick-and-place moves it)."""
    obj: str
    target_xy: list[float]
    call: str = ""  # a learned push's call that makes the move ("" when the library has none)

    @property
    def text(self) -> str:
        return (f"{self.obj} is too wide for the open fingers, so no pick-and-place moves it: push it along the "
                f"table until its centre is at {fmt(self.target_xy)}")


PUSH_KEYWORDS = ("obj", "target_xy")  # run()'s parameters for one push: which object, where its centre ends


@dataclass
class TurnMove:
    """An object turned about the vertical where it stands by `angle` (rad, + counter-clockwise) from its yaw
    now, as its yaw check computes it (`turn`)."""
    obj: str
    angle: float
    call: str = ""  # a learned turn's call that makes the move ("" when the library has none)

    @property
    def text(self) -> str:
        way = "counter-clockwise" if self.angle > 0 else "clockwise"
        return (f"{self.obj}: turn it {abs(math.degrees(self.angle)):.0f} degrees {way} where it stands "
                f"(angle={self.angle:g} rad from its yaw now)")


TURN_KEYWORDS = ("cube_name", "angle")  # run()'s parameters for one turn: which object, by how much


@dataclass
class Decomposition:
    subgoals: list[SubGoal] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    pushes: list[PushMove] = field(default_factory=list)  # moves the solver computed that no pick-and-place makes
    joints: list[JointMove] = field(default_factory=list)  # joints the checks need carried, in check order
    turns: list[TurnMove] = field(default_factory=list)  # objects the checks need turned where they stand
    whole_call: str = ""  # one call of a learned skill that does every sub-goal ("" when none does)
    whole_by: str = ""  # that skill's name
    whole_moves: bool = False  # the whole call makes the joint moves, pushes and turns too (skill_cover.cover_task)
    made_by_turns: list[str] = field(default_factory=list)
    """The notes (among `notes`) on a yaw check that a turn where the object stands makes whole: still said to a
    planner (the turn is the skill's, and the prompts stay as recorded), but nothing left undone once every turn
    carries a learned call (`undone`)."""

    def undone(self) -> list[str]:
        """The notes on what no computed move makes: what is left to a model's code."""
        return [n for n in self.notes if n not in self.made_by_turns]

    def to_dict(self) -> dict[str, Any]:
        # whole_moves and made_by_turns only when set: a decomposition without them is the dict every recording holds
        return {"subgoals": [asdict(s) for s in self.subgoals], "notes": list(self.notes), "pushes": [p.text for p in self.pushes],
                "joints": [asdict(j) for j in self.joints], "turns": [t.text for t in self.turns],
                "whole_call": self.whole_call, "whole_by": self.whole_by} | ({"whole_moves": True} if self.whole_moves else {}) \
            | ({"made_by_turns": list(self.made_by_turns)} if self.made_by_turns else {})

    def status(self, results: Sequence[Any]) -> list[dict[str, Any]]:
        """Per sub-goal whether its checks passed (None: no check judges it, e.g. a parking move)."""
        out = []
        for s in self.subgoals:
            judged = [results[k] for k in s.checks if k < len(results)]
            out.append({"index": s.index, "obj": s.obj, "text": s.text,
                        "reached": all(r.passed for r in judged) if judged else None})
        return out

    def _uniform(self) -> bool:
        # One learned skill for every step keeps the steps a loop over one call; steps that would mix skills
        # with different keywords are shown with the seed skill (a small model copied one learned call's
        # keywords into every step of a mixed list and placed a cube on the table that belonged on top).
        return len({s.covered_by for s in self.subgoals}) == 1

    def shown_skills(self) -> list[str]:
        """The learned skills the prompt's sub-goal calls use, in step order (the planner lists them first)."""
        if self.whole_by:
            return [self.whole_by]
        if not self._uniform():
            return []
        return list(dict.fromkeys(s.covered_by for s in self.subgoals if s.covered_by != SEED_PLACE))

    def parameters(self) -> str:
        """run()'s keyword parameters with this task's values: the one-call skill's arguments, the single
        sub-goal's call arguments, or every object's name and target centre; with no sub-goal, the one joint
        move's fixture and travel."""
        if not self.subgoals:
            one = self._one_move()
            return one[1] if one is not None else ""
        if self.whole_call:
            return _call_args(self.whole_call)
        if len(self.subgoals) == 1:
            relative = self._relative()
            if relative:
                return ", ".join(f"{k}={json.dumps(v)}" for k, v in relative.items())
            return _call_args(self._single_call())
        names = ", ".join(json.dumps(s.obj) for s in self.subgoals)
        targets = ", ".join(fmt(s.target) for s in self.subgoals)
        return f"{SEQUENCE_KEYWORDS[0]}=[{names}], {SEQUENCE_KEYWORDS[1]}=[{targets}]"

    def parameter_names(self) -> list[str]:
        """The names of `parameters()` (the planner's example must not contradict them); [] without sub-goals."""
        if not self.subgoals:
            one = self._one_move()
            return list(one[0]) if one is not None else []
        if self.whole_call:
            return _call_keywords(self.whole_call)
        if len(self.subgoals) == 1:
            return list(self._relative()) or _call_keywords(self._single_call())
        return list(SEQUENCE_KEYWORDS)

    def _relative(self) -> dict[str, str]:
        """For one object set on one other with the seed skill: run()'s parameters are the two names
        (RELATIVE_KEYWORDS), and the target is read from the support at run time (rule 5), not given.

        Why: with the seed call's absolute target_xy/target_z as parameters, the 1.5B model's stack skill became
        a placement at the support's spot of the day. Such a skill is right on that layout only, and `cover`
        cannot re-target it (the spot is no parameter of any later task), so no later task reused it. With the
        two names it works wherever the support is, and `cover` maps them onto a later sub-goal's."""
        if len(self.subgoals) != 1:
            return {}
        s = self.subgoals[0]
        if s.action != "stack_on" or s.support is None or s.covered_by != SEED_PLACE:
            return {}
        return dict(zip(RELATIVE_KEYWORDS, (s.obj, s.support)))

    def _one_move(self) -> tuple[tuple[str, str], str] | None:
        """For a task with no sub-goal whose one move is one joint's, one push's or one turn's: its run()
        keywords and their values (`fixture="drawer", travel=0.08`); None otherwise."""
        if len(self.joints) + len(self.pushes) + len(self.turns) != 1:
            return None
        if self.pushes:
            p = self.pushes[0]
            return PUSH_KEYWORDS, f"{PUSH_KEYWORDS[0]}={json.dumps(p.obj)}, {PUSH_KEYWORDS[1]}={fmt(p.target_xy)}"
        if self.turns:
            t = self.turns[0]
            return TURN_KEYWORDS, f"{TURN_KEYWORDS[0]}={json.dumps(t.obj)}, {TURN_KEYWORDS[1]}={t.angle:g}"
        j = self.joints[0]
        return JOINT_KEYWORDS, f"{JOINT_KEYWORDS[0]}={json.dumps(j.fixture)}, {JOINT_KEYWORDS[1]}={j.travel:g}"

    def move_figures(self) -> bool:
        """Whether `parameters()` are one joint's, push's or turn's move: numbers there are that move's
        figures, which a skill's defaults must not contradict (`run_defaults.mend_run_defaults`)."""
        return not self.subgoals and self._one_move() is not None

    def _joint_lines(self) -> list[str]:
        """Each joint move, with the learned skill's call that makes it when the library has one."""
        return [line for j in self.joints for line in [f"Note: {j.text}"] + ([f"   {j.call}"] if j.call else [])]

    def _push_lines(self) -> list[str]:
        """Each push, with the learned push's call that makes it when the library has one."""
        return [line for p in self.pushes for line in [f"Note: {p.text}"] + ([f"   {p.call}"] if p.call else [])]

    def _turn_lines(self) -> list[str]:
        """Each turn, with the learned turn's call that makes it when the library has one."""
        return [line for t in self.turns for line in [f"Note: {t.text}"] + ([f"   {t.call}"] if t.call else [])]

    def _steps(self) -> list[tuple[str, str]]:
        """(text, call) of every step in order: joint moves before the placements, the placements, the joint
        moves after them. Without joint moves these are the sub-goals as they always were numbered."""
        uniform = self._uniform()
        joint = lambda j: (j.text, j.call or "(no library skill does this yet: carry the handle in this skill)")  # noqa: E731
        return [joint(j) for j in self.joints if j.when == "before"] + \
            [(s.text, s.call if uniform or not s.seed_call else s.seed_call) for s in self.subgoals] + \
            [joint(j) for j in self.joints if j.when != "before"]

    def _single_call(self) -> str:
        s = self.subgoals[0]
        return s.call if self._uniform() or not s.seed_call else s.seed_call

    def prompt_text(self, relative_read: bool = False, only: Collection[str] = ()) -> str:
        """The planner's `Sub-goals` section: numbered steps with their calls, then what is left. With no
        sub-goal the pushes and joint moves still go out: each names a target rvlab computed (where a too-wide
        object's centre must end, how far to carry a handle), which the model must never work out itself. The
        other notes only explain why a check is no sub-goal, which the checks and the API already say.

        `relative_read` (the planner's cut example, which reads the support's position itself): for one object
        set on one other (`_relative`), the step says where its target is read instead of the seed call with
        that target written out. Why: shown both, the 1.5B model copied the written-out target into the
        example's call, which validation refuses (a position where an object is now), in every recorded
        first attempt at a stack.

        `only` (the cut example's run() keywords): when they are some of the parameters but not all (the example
        computes the others itself, `planner.agreeing_example`), the parameters line gives just those. Why: shown
        the box example's run(cube_name) beside a line asking for cube_name, target_xy and target_z, the 1.5B model
        declared all three and used one, in 4 of 4 recorded ladders; direct reuse cannot re-target such a
        skill (a position default nothing names), so a later "put cube_red in the box" was planned again."""
        if not self.subgoals:
            if not (self.pushes or self.joints or self.turns):
                return ""
            lines = ["## Moves computed from the checks"] + self._push_lines() + \
                self._joint_lines() + self._turn_lines()
            parameters = self._shown_parameters(only)
            if parameters:
                lines.append(f"run() keyword parameters with this task's values (use them as the defaults): {parameters}")
            return "\n".join(lines)
        lines = ["## Sub-goals (computed from the checks; do them in this order" +
                 (")" if self.whole_call else ", one call each)")]
        relative = relative_read and bool(self._relative())
        for number, (text, call) in enumerate(self._steps(), start=1):
            lines.append(f"{number}. {text}")
            lines.append(f"   {READ_AT_RUN_TIME}" if relative else f"   {call}")
        if self.whole_call:
            lines.append(f"All of them in one call of the learned skill {self.whole_by} (verified on a task of this "
                         f"kind; it does the sub-goals in this order):")
            lines.append(f"   {self.whole_call}")
        lines += [f"Note: {n}" for n in self.notes] + self._push_lines() + self._turn_lines()
        parameters = self._shown_parameters(only)
        if parameters:
            lines.append(f"run() keyword parameters with this task's values (use them as the defaults): {parameters}")
        return "\n".join(lines)

    def _shown_parameters(self, only: Collection[str]) -> str:
        """`parameters()`, or just the ones in `only` when those are some of them but not all."""
        parameters = self.parameters()
        names = self.parameter_names()
        keep = [n for n in names if n in only]
        if not keep or len(keep) == len(names):
            return parameters
        values = parameter_values(parameters)
        return ", ".join(f"{k}={json.dumps(values[k])}" for k in keep if k in values)


SEQUENCE_KEYWORDS = ("cube_names", "targets")  # run()'s parameters for several sub-goals: each name and its target
RELATIVE_KEYWORDS = ("top_cube", "bottom_cube")  # for one object set on another: the two names


READ_AT_RUN_TIME = (f"its target is read when the skill runs: {RELATIVE_KEYWORDS[1]}'s x, y from "
                    f"robot.get_object_position({RELATIVE_KEYWORDS[1]}), z by rule 5; {RELATIVE_KEYWORDS[0]} is the "
                    f"object moved")
"""The step line of a placement onto one other object whose target run() reads (`prompt_text(relative_read=True)`):
which parameter names the support, and that its position is read when the skill runs (rule 5 gives the height)."""


def _call_keywords(call: str) -> list[str]:
    """`skills.call("x", a=1, b=[2])` -> ["a", "b"]; [] for anything that is not such a call."""
    try:
        node = ast.parse(call, mode="eval").body
    except SyntaxError:
        return []
    return [k.arg for k in node.keywords if k.arg] if isinstance(node, ast.Call) else []


def _call_args(call: str) -> str:
    """`skills.call("x", a=1, b=[2])` -> `a=1, b=[2]`; "" for anything that is not such a call."""
    try:
        node = ast.parse(call, mode="eval").body
        if not isinstance(node, ast.Call):
            return ""
        return ", ".join(f"{k.arg}={json.dumps(ast.literal_eval(k.value))}" for k in node.keywords)
    except (SyntaxError, ValueError):
        return ""


def rounded(v: float) -> float:
    """A figure as the sub-goals show it: to 0.1 mm, never -0.0 (the prompts' one format for coordinates)."""
    return round(float(v), 4) + 0.0


def fmt(values: Sequence[float]) -> str:
    """A coordinate list as the prompts write it: `[x, y, z]`, each figure `rounded` and written with `:g`."""
    return "[" + ", ".join(f"{rounded(v):g}" for v in values) + "]"
