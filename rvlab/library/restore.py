"""Finding an intact copy of a damaged skill version, for `rvlab skills doctor`.

A sidecar records the sha256 of the exact code that was stored, so any byte-identical copy anywhere can
replace a truncated, emptied or overwritten code file. Where copies live:

- the run directory that produced the skill (`provenance.run_id`, under the home's `runs/`): the loop writes
  the skill exactly as stored to `attempts/<task>-<n>/skill.py`; older runs have only `code.py` (and
  `generated.py`) as the planner wrote it, before the store renamed it, so those are also tried with the
  store's SKILL_METADATA rewrite applied (`rvlab.skillcode.set_metadata`, the one the loop uses) for the
  sidecar's name, description and tags;
- the repository's seed skills, for seeds (`provenance.seed_file`);
- exports (`rvlab skills export` archives) and directories given with `doctor --from PATH`.

Only a copy whose sha256 equals the sidecar's is ever used, so a restore can never install other code.
"""

from __future__ import annotations

import hashlib
import tarfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator

from rvlab.library.records import SkillRecord
from rvlab.skillcode import set_metadata

MAX_COPY_BYTES = 1_000_000  # a skill file is far smaller; bigger candidates are not read
MAX_FILES_PER_SOURCE = 200_000
RUN_FILES = ("skill.py", "code.py", "generated.py")


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


@dataclass
class Found:
    data: bytes
    where: str  # a path, or `archive!member`


@dataclass
class CopyFinder:
    """Looks for a byte-identical copy of a stored version in runs, seeds and `--from` sources."""

    runs_dirs: list[Path] = field(default_factory=list)
    sources: list[Path] = field(default_factory=list)  # export archives, or directories (libraries, runs)
    seed_dir: Path | None = None
    _pool: dict[str, Found] | None = None  # sha -> copy, from `sources` (read once)
    problems: list[str] = field(default_factory=list)  # sources that could not be read

    def searched(self, record: SkillRecord) -> str:
        """Where `find` looked for this record, for the report."""
        places = []
        run_id = _run_id(record)
        if run_id:
            places.append(" or ".join(str(d / run_id) for d in self.runs_dirs) or f"the run {run_id} (no runs dir)")
        else:
            places.append("no run directory (its provenance names no run)")
        if _seed_file(record) and self.seed_dir is not None:
            places.append(str(self.seed_dir / _seed_file(record)))
        places.append(", ".join(map(str, self.sources)) if self.sources else "no export (give doctor --from ARCHIVE)")
        return "; ".join(places)

    def find(self, record: SkillRecord) -> Found | None:
        want = record.sha256
        if not want:
            return None
        for candidate in self._run_candidates(record):
            if sha256_bytes(candidate.data) == want:
                return candidate
        seed = _seed_file(record)
        if seed and self.seed_dir is not None:
            found = _read(self.seed_dir / seed)
            if found is not None and sha256_bytes(found.data) == want:
                return found
        return self._from_sources().get(want)

    # -- the run directory ----------------------------------------------------------------------------

    def _run_candidates(self, record: SkillRecord) -> Iterator[Found]:
        run_id = _run_id(record)
        if not run_id or "/" in run_id or run_id.startswith("."):
            return
        for runs in self.runs_dirs:
            attempts = runs / run_id / "attempts"
            if not attempts.is_dir():
                continue
            for name in RUN_FILES:
                for path in sorted(attempts.glob(f"*/{name}")):
                    found = _read(path)
                    if found is None:
                        continue
                    yield found
                    if name != "skill.py":  # the planner's code, before the store rewrote its metadata
                        yield from _renamed(found, record)

    # -- exports and other directories --------------------------------------------------------------------

    def _from_sources(self) -> dict[str, Found]:
        if self._pool is None:
            self._pool = {}
            for source in self.sources:
                try:
                    copies = _archive_copies(source) if source.is_file() else _directory_copies(source)
                    for found in copies:
                        self._pool.setdefault(sha256_bytes(found.data), found)
                except (OSError, tarfile.TarError, EOFError, ValueError) as exc:
                    self.problems.append(f"cannot read {source}: {exc}")
        return self._pool


def _run_id(record: SkillRecord) -> str:
    return str(record.provenance.extra.get("run_id") or "")


def _seed_file(record: SkillRecord) -> str:
    name = str(record.provenance.extra.get("seed_file") or "")
    return name if name and "/" not in name and not name.startswith(".") else ""


def _read(path: Path) -> Found | None:
    try:
        if not path.is_file() or path.stat().st_size > MAX_COPY_BYTES:
            return None
        return Found(path.read_bytes(), str(path))
    except OSError:
        return None


def _renamed(found: Found, record: SkillRecord) -> Iterator[Found]:
    """`found` with the store's metadata rewrite applied, as the loop did before storing it."""
    try:
        source = found.data.decode("utf-8")
    except UnicodeDecodeError:
        return
    variants: list[tuple[str, str, list[str] | None]] = [(record.name, record.description, None)]
    if record.tags:
        variants.append((record.name, record.description, list(record.tags)))
    for name, description, tags in variants:
        try:
            text = set_metadata(source, name, description, tags)
        except Exception:  # noqa: BLE001 - code that does not parse cannot be the stored version
            return
        yield Found(text.encode("utf-8"), f"{found.where} (SKILL_METADATA as stored)")


def _archive_copies(archive: Path) -> Iterator[Found]:
    """Skill files in an export archive, read into memory member by member (never extracted)."""
    with tarfile.open(archive, "r:*") as tar:
        for count, member in enumerate(tar):
            if count >= MAX_FILES_PER_SOURCE:
                return
            if not member.isfile() or member.size > MAX_COPY_BYTES or not member.name.endswith(".py"):
                continue
            fh = tar.extractfile(member)
            if fh is not None:
                yield Found(fh.read(), f"{archive}!{member.name}")


def _directory_copies(directory: Path) -> Iterable[Found]:
    """Python files under a directory (a library, a run directory, a copy of either)."""
    if not directory.is_dir():
        raise OSError(f"{directory} is neither an export archive nor a directory")
    for count, path in enumerate(sorted(directory.rglob("*.py"))):
        if count >= MAX_FILES_PER_SOURCE:
            return
        found = _read(path)
        if found is not None:
            yield found
