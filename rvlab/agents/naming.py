"""A stored skill's name and description are the library's business, not a reason to fail an attempt.

A small model names its skill after the task (`put_red_cube_on_green`) or copies the task's coordinates into
the description. Neither makes the code run wrongly, so the planner's validation no longer refuses them;
instead, when the skill is stored, a task-specific or clashing name is replaced by a generic one derived from
what the code does (the checks it was verified against and the skills it calls), and a description that
carries coordinates or object names by one derived from the checks and run()'s keywords. The model's own
name and description are kept in the provenance. The words come from the predicate classes themselves
(`goals.predicates.skill_words`: each class's verb, phrase and rank), so no table here names a predicate.

Pure functions over plain data: no library, no LLM. The code is read through `rvlab.skillcode` (the one model
of a skill's code and the one skill-name rule); the SKILL_METADATA rewrite itself, `set_metadata`, lives there
too, below the library, because `skills doctor` replays it (library.restore).
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from typing import Any, Collection, Iterable, Mapping, Sequence

from rvlab.goals.predicates import skill_words
from rvlab.skillcode import (SKILL_NAME_RULE, CodeUnparsable, SkillCode, code_of, set_metadata,
                             valid_skill_name)

__all__ = ["NOT_GIVEN", "UNNAMED", "NamingDecision", "carries_task_details", "complete_metadata", "decide_naming", "derived_description",
           "derived_name", "run_keywords", "set_metadata", "task_specific"]
_NUMBER_WORDS = {2: "two", 3: "three", 4: "four", 5: "five", 6: "six"}
_COORDS = re.compile(r"[\[(]\s*-?\d+(?:\.\d+)?(?:\s*,\s*-?\d+(?:\.\d+)?)+\s*[\])]|\b-?\d+\.\d+\s*(?:m\b)?")

UNNAMED = "learned_skill"
"""The name `complete_metadata` gives code that names itself nowhere (the planner's fallback): no name of the
model's, so the store always derives one. Kept as a name, the code without SKILL_METADATA that the cut example
asks for (`call_example`) stored a box skill as a second version of the placement skill before it, the two
taking the same keywords."""
NOT_GIVEN = "the code gave no name"

NOT_A_NAME = f"not a snake_case name ({SKILL_NAME_RULE})"
"""Why a name that breaks the one name rule is replaced (the rule stated, so the reason says what is allowed)."""


@dataclass
class NamingDecision:
    name: str
    description: str
    renamed: str = ""  # why the name was replaced ("" = the model's name was kept)
    redescribed: bool = False

    @property
    def replaced_given_name(self) -> bool:
        """A name the model gave was replaced (not the placeholder of code that gave none): worth a notice."""
        return bool(self.renamed) and self.renamed != NOT_GIVEN


def task_specific(name: str, object_names: Collection[str], colours: Collection[str], task_name: str = "") -> str:
    """Why `name` names one task rather than a behaviour ("" when it is generic)."""
    if not valid_skill_name(name or ""):
        return NOT_A_NAME
    tokens = name.split("_")
    named = sorted({o for o in object_names if o != "box" and o in name} | {c for c in colours if c in tokens})
    if named:
        return f"mentions {', '.join(named)}"
    if any(t.isdigit() or re.fullmatch(r"v\d+", t) for t in tokens) or tokens[0] == "task":
        return "looks like a task label"
    if task_name and name == task_name and re.search(r"\d", name):
        return "is the task's name"
    return ""


def _noun(moved: Sequence[str], shapes: Mapping[str, str]) -> str:
    kinds = {shapes.get(o, "box") for o in moved}
    base = "cube" if kinds <= {"box"} else "cylinder" if kinds == {"cylinder"} else "object"
    return base if len(moved) <= 1 else base + "s"


def derived_name(check_kinds: Sequence[str], moved: Sequence[str], shapes: Mapping[str, str],
                 using: Sequence[str] = (), pushed: Collection[str] = ()) -> str:
    """`stack_cubes`, `put_cubes_in_box`, `place_cube`, `arrange_objects`: what the checks ask, generically (the
    verb of the best-ranked predicate's words, `goals.predicates.skill_words`; `move` when none has words).
    `using`: the learned skills a composite calls, named after it (`move_cube_with_open_lid`), so composites of
    one kind of check that call different skills are different skills, not versions of one. `pushed`: the
    moved objects too wide to grasp; when they are all it moves, the skill pushes (`push_object`): a block
    pushed to a spot was stored as `place_cube`, a pick-and-place's name for a skill no pick-and-place is."""
    words = skill_words(check_kinds)
    verb = words[0].verb if words else "move"
    noun = _noun(moved, shapes)
    if moved and all(o in pushed for o in moved):
        verb, noun = "push", "object" if len(moved) == 1 else "objects"
    name = f"put_{noun}_in_box" if verb == "put_in_box" else f"{verb}_{noun}"
    if using:
        name = f"{name}_with_{'_and_'.join(using)}"
    return name if valid_skill_name(name) else name[:60].rstrip("_")


def derived_description(check_kinds: Sequence[str], params: Iterable[str]) -> str:
    """The checks' predicates' phrases by rank (each predicate's own words), and run()'s keywords."""
    phrases: list[str] = []
    for words in skill_words(check_kinds):
        if words.phrase not in phrases:
            phrases.append(words.phrase)
    what = "; ".join(phrases) if phrases else "move objects to new positions"
    keywords = ", ".join(params)
    text = what[0].upper() + what[1:] + "."
    return text + (f" Objects and targets are keyword parameters: {keywords}." if keywords else "")


def carries_task_details(description: str, object_names: Collection[str]) -> bool:
    """Coordinates or object names in a description tie it to one task's layout."""
    return bool(_COORDS.search(description or "")) or any(
        o != "box" and re.search(rf"\b{re.escape(o)}\b", description or "") for o in object_names)


def _unique(name: str, taken: Any, words: Sequence[str]) -> str:
    """`name`, or `name` with a distinguishing word (the count of moved objects, then letters) when taken."""
    if not taken(name):
        return name
    for word in words:
        candidate = f"{name}_{word}" if word else name
        if not taken(candidate):
            return candidate
    for letter in "bcdefghijklmnopqrstuvwxyz":
        candidate = f"{name}_variant_{letter}"
        if not taken(candidate):
            return candidate
    return name


def decide_naming(name: str, description: str, *, params: Sequence[str], calls: Collection[str],
                  check_kinds: Sequence[str], moved: Sequence[str], shapes: Mapping[str, str],
                  object_names: Collection[str], colours: Collection[str], task_name: str,
                  existing_params: Mapping[str, Sequence[str] | None],
                  pushed: Collection[str] = ()) -> NamingDecision:
    """The name and description to store a verified skill under.

    `existing_params`: library skill name -> its run() keywords (None: any). Storing under an existing name
    makes a new version of that skill, which is right only when it takes the same keywords; a name the code
    itself calls through skills.call would make the stored skill call itself.
    """
    def clash(candidate: str) -> bool:
        if candidate in calls:
            return True
        if candidate not in existing_params:
            return False
        theirs = existing_params[candidate]
        return theirs is not None and sorted(theirs) != sorted(params)

    why = NOT_GIVEN if name == UNNAMED else task_specific(name, object_names, colours, task_name)
    if not why and clash(name):
        why = "is a library skill it calls" if name in calls else "is taken by a library skill with other keywords"
    final = name
    if why:
        count = _NUMBER_WORDS.get(len(moved), "")
        final = _unique(derived_name(check_kinds, moved, shapes, pushed=pushed), clash, [count] if count else [])
    redescribe = not (description or "").strip() or carries_task_details(description, object_names)
    final_description = derived_description(check_kinds, params) if redescribe else description
    reason = "" if not why else NOT_GIVEN if why == NOT_GIVEN else f"the model's name {name!r} {why}"
    return NamingDecision(final, final_description, reason, redescribe)


def run_keywords(source: str | SkillCode) -> list[str]:
    """run()'s keyword names (after `robot`), for the clash rule; [] when unreadable."""
    try:
        runs = code_of(source).runs
    except CodeUnparsable:
        return []
    first = next((r for r in runs if not r.is_async), None)  # the first plain `def run`, as this always read it
    return list(first.keywords) if first is not None else []


def complete_metadata(source: str | SkillCode, fallback_name: str, fallback_description: str) -> str:
    """Fill what SKILL_METADATA lacks (a missing or malformed name, an empty description, no tags), so that a
    cosmetic slip never costs an attempt; the store derives the final name anyway. Unparsable code and a
    non-literal SKILL_METADATA are left for validation to report."""
    try:
        code = code_of(source)
    except CodeUnparsable as exc:
        assert isinstance(source, str)  # a SkillCode parsed
        if isinstance(exc.error, SyntaxError):
            return _rebuild_broken_metadata(source, fallback_name, fallback_description)
        return source
    source = code.source
    decl = code.metadata
    if decl is None:
        if not any(not r.is_async for r in code.runs):
            return source
        meta_line = "SKILL_METADATA = " + repr({"name": fallback_name, "description": fallback_description,
                                                 "tags": []}) + "\n\n"
        lines = source.splitlines(keepends=True)
        at = next((i for i, line in enumerate(lines) if not line.startswith(("import ", "from ", "#")) and line.strip()),
                  0)
        return "".join(lines[:at]) + meta_line + "".join(lines[at:])
    meta = decl.mapping
    if meta is None:  # not a literal, or not a dict
        return source
    name = meta.get("name")
    fix_name = fallback_name if not valid_skill_name(name) else None
    if isinstance(name, str) and fix_name:
        slug = re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")
        fix_name = slug if valid_skill_name(slug) else fallback_name
    description = meta.get("description")
    fix_description = fallback_description if not isinstance(description, str) or not description.strip() else None
    tags = meta.get("tags")
    fix_tags = None
    if not isinstance(tags, list) or not all(isinstance(t, str) for t in tags):
        fix_tags = [str(t) for t in tags] if isinstance(tags, list) else ["skill"]
    if not (fix_name or fix_description or fix_tags):
        return source
    return set_metadata(code, fix_name, fix_description, fix_tags)


_META_NAME = re.compile(r"""["']name["']\s*:\s*["']([^"']+)["']""")


def _rebuild_broken_metadata(source: str, fallback_name: str, fallback_description: str) -> str:
    """A syntax error inside SKILL_METADATA alone (a small model pasted the task's checks, quotes and all, into
    the description) is cosmetic: replace that statement with a fresh literal (the model's name if it can be
    read) when the rest of the module then parses; otherwise leave the source for validation to report."""
    lines = source.splitlines(keepends=True)
    start = next((i for i, line in enumerate(lines) if line.startswith("SKILL_METADATA")), None)
    if start is None:
        return source
    match = _META_NAME.search(lines[start])
    name = match.group(1) if match else fallback_name
    slug = re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")
    meta = {"name": slug if valid_skill_name(slug) else fallback_name, "description": fallback_description,
            "tags": ["skill"]}
    fresh = "SKILL_METADATA = " + repr(meta) + "\n"
    stop = next((i for i in range(start + 1, len(lines)) if lines[i].startswith(("def ", "import ", "from ", "@",
                                                                             "class "))), len(lines))
    for end in range(start, min(stop, start + 20)):  # the metadata statement only: never a line of code
        candidate = "".join(lines[:start]) + fresh + "".join(lines[end + 1:])
        try:
            ast.parse(candidate)
        except SyntaxError:
            continue
        return candidate
    return source
