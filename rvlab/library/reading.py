"""Reading a library's files: names, versions, sidecars and code, each read checked before it is served.

Why a module of its own: reading needs only the files (no index, no embedding model, no write lock), so
`skills list` works while another process holds the embedded index; keeping the read path apart makes it
plain that nothing here writes (except noting problems in memory) or opens the index, apart from the
server-mode sync before the cache is first read (the `remote` it is given: `indexing.LibraryIndex`).

Every read that serves code (`load`, `source`, `list`, `get`) compares it with the sha256 in its sidecar
(`verified_source`): a truncated or edited file is noted in `problems` and not served. `read_source` and
`read_sidecar` are the unchecked views doctor uses.

`SkillReader` is handed what it reads (the directory, the problem log, and in server mode the remote cache
it syncs); `rvlab.library.store.SkillLibrary` holds one and serves its read methods.
"""

from __future__ import annotations

import difflib
import hashlib
import json
from pathlib import Path
from typing import Protocol

from rvlab.filesize import FileTooLarge, read_at_most
from rvlab.library import dirlayout
from rvlab.library.errors import LibraryError, LibraryUnreadable, SidecarError, SkillDamaged, SkillNotFound
from rvlab.library.problems import ProblemLog
from rvlab.library.records import Provenance, SkillRecord
from rvlab.library.refs import parse_ref, resolve
from rvlab.library.skillfile import parse_skill, valid_name
from rvlab.sandbox.policy import MAX_SOURCE_BYTES

MAX_SIDECAR_BYTES = 1_000_000  # a sidecar is a few kB; one bigger is damaged, not read into memory


def read_code_bytes(path: Path) -> bytes:
    """A stored code file's bytes, never more than the biggest skill: a bigger file raises LibraryError before
    it is read (a library file replaced by a huge one must not cost its size in memory on every listing)."""
    try:
        return read_at_most(path, MAX_SOURCE_BYTES)
    except FileTooLarge as exc:
        raise LibraryError(f"cannot read {exc}: more than any skill can be; `rvlab skills doctor` moves it "
                           "aside") from None


class RemoteCache(Protocol):
    """A library shared through a Qdrant server, of which the directory is a cache (`indexing.LibraryIndex`)."""

    def ensure_synced(self) -> None:
        """Sync the cache with the server once, before the files are first read (best effort)."""

    def pull(self, names: list[str]) -> None:
        """Take these names' versions from the server now (best effort)."""


class SkillReader:
    """The read path of a library: files in, records and verified code out.

    Given the library's directory and the problem log it notes damage in; `remote` (server mode only) is the
    cache sync that runs before the files are first read and when a name is missing."""

    def __init__(self, root: Path, problems: ProblemLog, remote: RemoteCache | None = None) -> None:
        self.root = root
        self.problems = problems
        self.remote = remote

    def _ensure_shared(self) -> None:
        if self.remote is not None:
            self.remote.ensure_synced()

    def _pull(self, names: list[str]) -> None:
        if self.remote is not None:
            self.remote.pull(names)

    @property
    def skills_dir(self) -> Path:
        return self.root / dirlayout.SKILLS_DIR

    def names(self) -> list[str]:
        """Skill names with at least one stored version (SkillSource); in server mode after the cache's sync."""
        self._ensure_shared()
        try:
            dirs = sorted(p for p in self.skills_dir.iterdir() if p.is_dir() and valid_name(p.name))
        except FileNotFoundError:
            return []
        except OSError as exc:
            raise LibraryUnreadable(f"cannot read {self.skills_dir}: {exc.strerror or exc}") from None
        return [d.name for d in dirs if self.versions(d.name)]

    def versions(self, name: str) -> list[int]:
        """Stored versions of `name`, ascending. A version exists when its code file does."""
        self._ensure_shared()
        directory = self.skills_dir / name
        try:
            files = list(directory.iterdir())
        except (FileNotFoundError, NotADirectoryError):
            return []
        except OSError as exc:
            raise LibraryUnreadable(f"cannot read {directory}: {exc.strerror or exc}") from None
        out = []
        for f in files:
            m = dirlayout.VERSION_FILE_RE.match(f.name)
            if m and m.group(2) == "py":
                out.append(int(m.group(1)))
        return sorted(out)

    def read_source(self, name: str, version: int) -> str:
        """The code file as it is on disk, unchecked (doctor's view); everything that serves a skill goes
        through `load` / `verified_source`, which compare it with the sidecar's sha256 first."""
        path = dirlayout.code_path(self.root, name, version)
        try:
            return read_code_bytes(path).decode("utf-8")
        except FileNotFoundError:
            raise SkillNotFound(f"{name}@{version}: {path} does not exist") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise LibraryError(f"cannot read {path}: {exc}") from None

    def verified_source(self, record: SkillRecord) -> str:
        """The code of `record`'s version, after checking it against the sha256 its sidecar recorded.

        Why on every read: a truncated or emptied file still parses often enough to be listed, searched and
        run; only the hash says it is not what was verified. A mismatch raises SkillDamaged (and is noted)."""
        path = dirlayout.code_path(self.root, record.name, record.version)
        try:
            data = read_code_bytes(path)
        except FileNotFoundError:
            raise SkillNotFound(f"{record.ref}: {path} does not exist") from None
        except OSError as exc:
            raise LibraryError(f"cannot read {path}: {exc.strerror or exc}") from None
        expected = record.sha256
        if expected and hashlib.sha256(data).hexdigest() != expected:
            problem = (f"{record.ref}: {path} does not match the sha256 its sidecar recorded ({expected[:12]}...): "
                       "truncated, emptied or edited after it was stored; it is not served until "
                       "`rvlab skills doctor` restores it (from the run that produced it, or --from an export)")
            self._note(problem)
            raise SkillDamaged(problem)
        try:
            return data.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise LibraryError(f"cannot read {path}: {exc}") from None

    def read_sidecar(self, name: str, version: int) -> SkillRecord:
        """The stored sidecar as is; SidecarError if missing or damaged (doctor repairs)."""
        path = dirlayout.sidecar_path(self.root, name, version)
        try:
            data = json.loads(read_at_most(path, MAX_SIDECAR_BYTES).decode("utf-8"))
        except FileNotFoundError:
            raise SidecarError(f"{path}: sidecar missing") from None
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise SidecarError(f"{path}: not readable JSON ({exc})") from None
        try:
            record = SkillRecord.from_dict(data)
        except SidecarError as exc:
            raise SidecarError(f"{path}: {exc}") from None
        if record.name != name or record.version != version:
            raise SidecarError(f"{path}: says {record.name}@{record.version}, but its location says {name}@{version}")
        return record

    def load(self, name: str, version: int) -> SkillRecord:
        """A version's record. A damaged or missing sidecar is rebuilt in memory from the code (and noted in
        `problems`), so one bad file never hides a skill; the code file itself must be readable."""
        try:
            record = self.read_sidecar(name, version)
        except SidecarError as exc:
            source = self.read_source(name, version)
            parsed = parse_skill(source, str(dirlayout.code_path(self.root, name, version)))
            record = SkillRecord.from_parsed(parsed, version, Provenance(source="recovered"))
            record.name = name
            self._note(f"{exc}; using the code's own metadata (run `rvlab skills doctor` to repair)")
            return record
        self.verified_source(record)  # SkillDamaged when the code is not what the sidecar describes
        return record

    def _note(self, problem: str) -> None:
        self.problems.note(problem)

    def records(self, name: str) -> list[SkillRecord]:
        """Every readable version of `name`, ascending; unreadable ones are noted in `problems`."""
        out = []
        for v in self.versions(name):
            try:
                out.append(self.load(name, v))
            except LibraryError as exc:
                self._note(str(exc))
        return out

    def get(self, ref: str, version: int | None = None) -> SkillRecord:
        """`get("name")` (resolved version), `get("name@2")` or `get("name", 2)`; SkillNotFound otherwise."""
        name, pinned = parse_ref(ref)
        pinned = version if version is not None else pinned
        versions = self.versions(name)
        if self.remote is not None and (not versions or (pinned is not None and pinned not in versions)):
            self._pull([name])  # stored elsewhere since this cache last synced?
            versions = self.versions(name)
        if not versions:
            close = difflib.get_close_matches(name, self.names(), n=3)
            hint = f"; did you mean {', '.join(close)}?" if close else "; see `rvlab skills list`"
            raise SkillNotFound(f"no skill named {name!r} in {self.root}{hint}")
        if pinned is not None:
            if pinned not in versions:
                raise SkillNotFound(f"{name} has no version {pinned}; stored versions: "
                                    + ", ".join(f"{name}@{v}" for v in versions))
            return self.load(name, pinned)
        record = resolve(self.records(name))
        if record is None:
            raise LibraryError(f"no readable version of {name} in {self.skills_dir / name}; run `rvlab skills doctor`")
        return record

    def source(self, ref: str) -> str | None:
        """The code a bare name resolves to, or the pinned `name@N` (SkillSource); None if there is none, or
        if its code does not match its sidecar's sha256 (noted in `problems`)."""
        try:
            record = self.get(ref)
            return self.verified_source(record)
        except LibraryError:
            return None

    def list(self) -> list[SkillRecord]:
        """The resolved version of every skill, by name."""
        out = []
        for name in self.names():
            record = resolve(self.records(name))
            if record is not None:
                out.append(record)
        return out

    def damaged(self) -> list[str]:
        """One line per stored version that is not served, each naming `rvlab skills doctor`: code that does
        not match its sidecar's sha256, cannot be read, or is missing beside its sidecar. A run says these
        before its first task: otherwise it learns such a skill again as if it had never been stored."""
        try:
            dirs = sorted(p for p in self.skills_dir.iterdir() if p.is_dir() and valid_name(p.name))
        except OSError:
            return []  # no skills directory: nothing stored, nothing damaged
        lines = []
        for directory in dirs:
            versions = self.versions(directory.name)
            for version in versions:
                try:
                    self.load(directory.name, version)
                except LibraryError as exc:
                    lines.append(str(exc) if "skills doctor" in str(exc) else f"{exc}; run `rvlab skills doctor`")
            for sidecar in sorted(directory.glob("v*.json")):
                m = dirlayout.VERSION_FILE_RE.match(sidecar.name)
                if m and int(m.group(1)) not in versions:
                    lines.append(f"{directory.name}@{m.group(1)}: its code file is missing beside {sidecar}; "
                                 "`rvlab skills doctor` restores it from the run that produced it")
        return lines

    def all_records(self) -> list[SkillRecord]:
        return [r for name in self.names() for r in self.records(name)]

    def __len__(self) -> int:
        return len(self.names())

    def __contains__(self, ref: object) -> bool:
        return isinstance(ref, str) and self.source(ref) is not None
