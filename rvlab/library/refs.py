"""What a skill reference means: `name` / `name@N` parsed, and the version a bare name resolves to.

Pure functions over names and records, apart from the library object, because the read path (`get`),
the write path (`remove`), the index (which version a name's point carries) and the CLI (`commands`,
`trash`) must give the same answers, and the rule for a bare name must be written once.

Which version a bare name means: the newest whose last verification passed; failing that the newest never
verified (e.g. just seeded); failing that the newest. `name@N` pins a version.
"""

from __future__ import annotations

from rvlab.library.errors import SkillNotFound
from rvlab.library.records import SkillRecord
from rvlab.library.skillfile import valid_name
from rvlab.skillcode import SKILL_NAME_RULE


def parse_ref(ref: str) -> tuple[str, int | None]:
    """`name` -> (name, None); `name@2` or `name@v2` -> (name, 2). Raises SkillNotFound on nonsense."""
    name, sep, ver = ref.strip().partition("@")
    if not valid_name(name):
        raise SkillNotFound(f"{ref!r} is not a skill name: a name is {SKILL_NAME_RULE}; give NAME or "
                           f"NAME@VERSION")
    if not sep:
        return name, None
    ver = ver[1:] if ver[:1] in ("v", "V") else ver
    if not ver.isdigit() or int(ver) < 1:
        raise SkillNotFound(f"{ref!r}: the version after @ must be a positive number, e.g. {name}@2")
    return name, int(ver)


def resolve(records: list[SkillRecord]) -> SkillRecord | None:
    """The version a bare name means (see the module docstring)."""
    for status in ("verified", "unverified", "failed"):
        candidates = [r for r in records if r.status == status]
        if candidates:
            return max(candidates, key=lambda r: r.version)
    return None
