"""`rvlab skills doctor`: find drift between the files and the index, and repair it without losing data.

The rules: a code file is the truth when it matches the sha256 its sidecar recorded. One that does not
(truncated, emptied, overwritten) is restored from a byte-identical copy: the run directory that produced the
skill, the seed skills, or an export given with `--from` (`rvlab.library.restore`); the damaged file goes to
quarantine. Without a copy, code that still parses is kept as an edit (sidecar updated, marked unverified) and
code that does not is quarantined with its sidecar, reported as not restored. A sidecar that is missing or
damaged is rebuilt from its code (the damaged one is kept in quarantine); a sidecar whose code file is gone
gets its code back from a copy the same way, or goes to quarantine reported as missing code (for a person);
crash leftovers (`.tmp-*`) and unreadable sidecars without code go to quarantine too. A symbolic link among
the skills is moved aside itself, never followed or written through (then handled as a missing file). Nothing
is deleted. The index is then made to agree with the
files (missing, stale and orphan points), and a local index that cannot be opened is moved aside and rebuilt.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from rvlab.library import dirlayout
from rvlab.library.atomic import TMP_PREFIX, atomic_write_bytes
from rvlab.library.errors import InvalidSkill, LibraryError, LibraryLocked, SidecarError
from rvlab.library.reading import read_code_bytes
from rvlab.library.records import Provenance, SkillRecord
from rvlab.library.restore import CopyFinder, sha256_bytes
from rvlab.library.skillfile import parse_skill, valid_name
from rvlab.library.store import SkillLibrary, default_seed_dir


@dataclass
class Finding:
    kind: str  # what was wrong (see the `kind=` strings below)
    path: str
    detail: str
    action: str  # what doctor did about it
    repaired: bool = True


@dataclass
class DoctorReport:
    library: str
    findings: list[Finding] = field(default_factory=list)
    skills: int = 0
    versions: int = 0
    indexed: int | None = None

    @property
    def healthy(self) -> bool:
        """True when nothing is left that needs a person (everything found was repaired)."""
        return all(f.repaired for f in self.findings)

    def to_dict(self) -> dict[str, Any]:
        return {"library": self.library, "healthy": self.healthy, "skills": self.skills,
                "versions": self.versions, "indexed": self.indexed,
                "findings": [asdict(f) for f in self.findings]}


class _Doctor:
    def __init__(self, library: SkillLibrary, finder: CopyFinder) -> None:
        self.lib = library
        self.root = library.root
        self.finder = finder
        self.batch = dirlayout.stamp()
        self.report = DoctorReport(library=str(library.root))

    def add(self, kind: str, path: Path | str, detail: str, action: str, repaired: bool = True) -> None:
        self.report.findings.append(Finding(kind, str(path), detail, action, repaired))

    def quarantine(self, path: Path) -> Path:
        return dirlayout.move_aside(self.root, path, dirlayout.QUARANTINE_DIR, self.batch)

    # -- files ---------------------------------------------------------------------------------------

    def check_manifest(self) -> None:
        path = self.root / dirlayout.LIBRARY_FILE
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            if isinstance(data, dict) and data.get("id"):
                return
            detail = "has no library id"
        except FileNotFoundError:
            detail = "missing"
        except (OSError, ValueError) as exc:
            detail = f"not readable JSON ({exc})"
        action = "rewrote it"
        if path.exists():
            action = f"moved the old one to {self.quarantine(path)} and rewrote it"
        self.lib.manifest = self.lib._new_manifest()
        self.lib._write_manifest()
        self.add("manifest_damaged", path, detail, action)

    def check_leftovers(self, directory: Path) -> None:
        for p in sorted(directory.glob(TMP_PREFIX + "*")):
            if p.is_file():
                self.add("temp_file", p, "left over from an interrupted write",
                         f"moved to {self.quarantine(p)}")

    def check_skills(self) -> None:
        self.check_leftovers(self.root)
        skills_dir = self.lib.skills_dir
        for entry in sorted(skills_dir.iterdir()):
            if not entry.is_dir():
                if entry.name.startswith(TMP_PREFIX):
                    self.add("temp_file", entry, "left over from an interrupted write",
                             f"moved to {self.quarantine(entry)}")
                else:
                    self.add("stray_file", entry, "not a skill directory", "left in place", repaired=True)
                continue
            if entry.is_symlink():  # not followed: what it points to is outside the library's files
                self.add("symlink", entry, f"a symbolic link to {_link_target(entry)}, not a skill directory",
                         f"moved the link to {self.quarantine(entry)} (what it points to is untouched)",
                         repaired=False)
                continue
            if not valid_name(entry.name):
                self.add("stray_directory", entry, "not a valid skill name", "left in place", repaired=True)
                continue
            self.check_skill_dir(entry)

    def check_skill_dir(self, directory: Path) -> None:
        name = directory.name
        self.check_leftovers(directory)
        codes: dict[int, Path] = {}
        sidecars: dict[int, Path] = {}
        for f in sorted(directory.iterdir()):
            m = dirlayout.VERSION_FILE_RE.match(f.name)
            if m and f.is_symlink():
                self.move_link(f)  # then treated as missing: restored from a copy, or rebuilt from the code
            elif m:
                (codes if m.group(2) == "py" else sidecars)[int(m.group(1))] = f
        for version, sidecar in sorted(sidecars.items()):
            if version not in codes and self.restore_missing(name, version, sidecar):
                codes[version] = dirlayout.code_path(self.root, name, version)
        for version, code in sorted(codes.items()):
            self.check_version(name, version, code)
        if any(dirlayout.VERSION_FILE_RE.match(f.name) for f in directory.iterdir()):
            self.report.skills += 1

    def move_link(self, link: Path) -> None:
        """A library file that is a symbolic link is moved aside, never read or written through: a write would
        land wherever it points, and what it points to is no stored version."""
        target = _link_target(link)
        self.add("symlink", link, f"a symbolic link to {target}, not a file of the library",
                 f"moved the link to {self.quarantine(link)} (what it points to is untouched)")

    def restore_missing(self, name: str, version: int, sidecar: Path) -> bool:
        """A sidecar whose code file is gone: the code is written back from a byte-identical copy (the run
        that produced it, the seeds, `--from`) and True returned; else the sidecar is moved to quarantine
        (nothing deleted) and the version reported as missing code, for a person."""
        try:
            stored = self.lib.read_sidecar(name, version)
        except SidecarError:
            self.add("orphan_sidecar", sidecar, f"{name}@{version} has a sidecar but no code",
                     f"moved to {self.quarantine(sidecar)}")
            return False
        code = dirlayout.code_path(self.root, name, version)
        found = self.finder.find(stored)
        if found is not None:
            atomic_write_bytes(code, found.data)
            self.add("code_restored", code, f"{stored.ref}: the code file is missing",
                     f"restored it from {found.where}")
            return True
        self.add("code_missing", code, f"{stored.ref}: the code file is missing",
                 f"could not restore it: no copy with sha256 {stored.sha256[:12]}... in "
                 f"{self.finder.searched(stored)}; its sidecar moved to {self.quarantine(sidecar)}",
                 repaired=False)
        return False

    def restore(self, code: Path, stored: SkillRecord, data: bytes | None) -> bytes | None:
        """Replace a code file that does not match its sidecar's sha256 by an intact copy; the new bytes, or
        None when no copy was found."""
        found = self.finder.find(stored)
        if found is None:
            return None
        what = "is empty" if data == b"" else ("cannot be read" if data is None else
                                               f"does not match the sha256 in its sidecar ({stored.sha256[:12]}...)")
        moved = self.quarantine(code) if code.exists() else None
        atomic_write_bytes(code, found.data)
        kept = f"; the damaged file is kept as {moved}" if moved is not None else ""
        self.add("code_restored", code, f"{stored.ref}: the code {what}", f"restored it from {found.where}{kept}")
        return found.data

    def check_version(self, name: str, version: int, code: Path) -> None:
        sidecar = dirlayout.sidecar_path(self.root, name, version)
        try:
            stored: SkillRecord | None = self.lib.read_sidecar(name, version)
        except SidecarError:
            stored = None
        try:
            data: bytes | None = read_code_bytes(code)  # a huge file is not read: it counts as unreadable
        except (OSError, LibraryError):
            data = None
        if stored is not None and stored.sha256 and (data is None or sha256_bytes(data) != stored.sha256):
            data = self.restore(code, stored, data) or data
        unrestored = stored is not None and stored.sha256 and (data is None or sha256_bytes(data) != stored.sha256)
        try:
            if data is None:
                raise OSError(f"cannot read {code}")
            source = data.decode("utf-8")
            parsed = parse_skill(source, str(code))
        except (OSError, UnicodeDecodeError, InvalidSkill) as exc:
            moved = [str(self.quarantine(code))]
            if sidecar.exists():
                moved.append(str(self.quarantine(sidecar)))
            if stored is not None and unrestored:
                self.add("code_unreadable", code, str(exc), "could not restore it: no copy with sha256 "
                         f"{stored.sha256[:12]}... in {self.finder.searched(stored)}; moved to " + " and ".join(moved),
                         repaired=False)
            else:
                self.add("code_unreadable", code, str(exc), "could not restore it: its sidecar is missing or "
                         "damaged too, so which code was stored is unknown; moved to " + " and ".join(moved),
                         repaired=False)
            return
        self.report.versions += 1
        if parsed.name != name:
            self.add("name_mismatch", code, f"its SKILL_METADATA says {parsed.name!r}, its directory {name!r}; "
                     f"`skills.call({name!r})` still finds it", "left in place: rename one of them", repaired=False)
        try:
            record = self.lib.read_sidecar(name, version)
        except SidecarError as exc:
            record = SkillRecord.from_parsed(parsed, version, Provenance(source="recovered"))
            record.name = name
            if sidecar.exists():
                action = f"moved the damaged sidecar to {self.quarantine(sidecar)}; rebuilt it from the code"
                kind = "sidecar_damaged"
            else:
                action, kind = "rebuilt it from the code", "sidecar_missing"
            self.lib.write_record(record)
            self.add(kind, sidecar, str(exc), action + " (provenance lost: source 'recovered')")
            return
        old_sha = record.sha256
        if record.refresh_from(parsed):
            detail = "its fields disagreed with the code"
            if old_sha and old_sha != parsed.sha256:
                record.last_verified = None
                record.provenance.extra.setdefault("previous_sha256", old_sha)
                detail = (f"the code was edited after it was stored; no copy of the stored version (sha256 "
                          f"{old_sha[:12]}...) in {self.finder.searched(record)}, so the file is kept as an edit")
            self.lib.write_record(record)
            self.add("sidecar_stale", sidecar, detail,
                     "updated it from the code" + (" and marked it unverified" if record.last_verified is None
                                                   and old_sha != parsed.sha256 else ""))

    def check_quarantined_seeds(self) -> None:
        """A seed skill with no version left in the library whose files are in quarantine (this run or an
        earlier one put them there) is added again from the seed skills; one removed with `skills rm` is not."""
        seed_dir = self.finder.seed_dir
        quarantine = self.root / dirlayout.QUARANTINE_DIR
        if seed_dir is None or not quarantine.is_dir():
            return
        from rvlab.library.seeds import seed_files

        for seed in seed_files(seed_dir):
            name = seed.stem
            if self.lib.versions(name) or not any(quarantine.glob(f"*/{dirlayout.SKILLS_DIR}/{name}")):
                continue
            try:
                record = self.lib.add(seed.read_text(encoding="utf-8"),
                                      Provenance(source="seed", task=f"seed skill {seed.name}",
                                                 extra={"seed_file": seed.name}),
                                      verified=None, index=False, where=str(seed))
            except (OSError, UnicodeDecodeError, LibraryError) as exc:
                self.add("seed_missing", self.lib.skills_dir / name, f"the seed skill {name} is quarantined",
                         f"could not re-seed it from {seed}: {exc}", repaired=False)
                continue
            for finding in self.report.findings:  # its damaged or missing copy is no longer a loss
                if finding.kind in ("code_unreadable", "code_missing") and Path(finding.path).parent.name == name:
                    finding.repaired = True
            self.report.versions += 1
            self.add("seed_reseeded", dirlayout.code_path(self.root, name, record.version),
                     f"the seed skill {name} had no readable version left (its damaged files are in quarantine)",
                     f"re-seeded it from {seed} as {record.ref}")

    # -- index ---------------------------------------------------------------------------------------

    def check_index(self) -> None:
        lib = self.lib
        where = lib.index_config().where
        lib.close()  # reopen so this process's view is fresh
        before = set(lib.problems)
        try:
            index = lib.open_index(repair=True)
        except LibraryLocked as exc:
            self.add("index_locked", where, str(exc), "index not checked", repaired=False)
            return
        except LibraryError as exc:
            self.add("index_unavailable", where, str(exc), "index not checked", repaired=False)
            return
        for note in sorted(set(lib.problems) - before):
            if "damaged index was moved" in note:
                self.add("index_damaged", where, "could not be opened", note.replace("the damaged", "the") +
                         "; rebuilt from the files")
        if index.created:
            self.add("index_missing", where, "no collection", "built it from the files")
        if lib.qdrant_url:  # the collection is the shared library (shared.py), synced when it was opened
            self.report.indexed = index.count()
            return
        expected = {r.name: SkillLibrary.entry_for(r) for r in lib.list()}
        actual = index.entries()
        stale = [n for n, e in expected.items() if actual.get(n) != e]
        orphans = [n for n in actual if n not in expected]
        for name in stale:
            have, want = actual.get(name), expected[name]
            if have is None:
                detail = "not indexed"
            elif have.version != want.version:
                detail = f"indexed as {name}@{have.version}, the files resolve to {name}@{want.version}"
            else:
                detail = "the indexed description, tags or hash differ from the files"
            self.add("index_stale", f"{where}#{name}", detail, "re-indexed")
        for name in orphans:
            self.add("index_orphan", f"{where}#{name}", f"indexed but no stored version of {name}", "removed the point")
        if stale or orphans:
            lib.sync_index(stale + orphans)
        if index.count() != len(expected):
            self.add("index_count", where, f"{index.count()} points for {len(expected)} skills", "rebuilt the index")
            lib.reindex()
        self.report.indexed = lib.index.count()


def _link_target(link: Path) -> str:
    try:
        return str(link.readlink())
    except OSError:
        return "an unreadable target"


def run_doctor(library: SkillLibrary, *, check_index: bool = True, runs_dirs: list[Path] | None = None,
               sources: list[Path] | None = None, seed_dir: Path | None = None) -> DoctorReport:
    """Check and repair the library in place; the report lists every finding and what was done.

    Damaged code is restored from byte-identical copies in `runs_dirs` (default: the `runs/` next to the
    library, i.e. the home's), the seed skills (`seed_dir`, default the repository's) and `sources` (export
    archives or directories)."""
    runs = list(runs_dirs) if runs_dirs is not None else []
    beside = library.root.parent / "runs"
    if beside not in runs:
        runs.append(beside)
    finder = CopyFinder(runs_dirs=runs, sources=list(sources or []),
                        seed_dir=seed_dir if seed_dir is not None else default_seed_dir())
    doc = _Doctor(library, finder)
    with library.write_lock():
        doc.check_manifest()
        doc.check_skills()
        doc.check_quarantined_seeds()
        library.problems.clear()
        if check_index:
            doc.check_index()
    for problem in finder.problems:
        doc.add("source_unreadable", problem.split(":", 1)[0].removeprefix("cannot read "), problem,
                "not used", repaired=False)
    return doc.report


def dry_run_doctor(library: SkillLibrary, *, runs_dirs: list[Path] | None = None,
                   sources: list[Path] | None = None) -> DoctorReport:
    """What `run_doctor` would find and do, without changing anything: it runs on a copy of the library (its
    index too) in a temporary directory, and the report's paths name the real library. Against a Qdrant
    server the index is not checked (its repair would write to the server)."""
    import shutil
    import tempfile

    with tempfile.TemporaryDirectory(prefix="rvlab-doctor-") as tmp:
        copy = Path(tmp) / library.root.name
        shutil.copytree(library.root, copy, ignore=shutil.ignore_patterns(dirlayout.TRASH_DIR, dirlayout.WRITE_LOCK),
                        symlinks=True)
        clone = SkillLibrary(copy, embedder=library.embedder, seed_dir=None)
        runs = list(runs_dirs or []) + [library.root.parent / "runs"]
        try:
            report = run_doctor(clone, check_index=not library.qdrant_url, runs_dirs=runs, sources=sources)
        finally:
            clone.close()
    real, fake = str(library.root), str(copy)
    for finding in report.findings:
        finding.path, finding.detail, finding.action = (text.replace(fake, real) for text in
                                                        (finding.path, finding.detail, finding.action))
    report.library = real
    return report
