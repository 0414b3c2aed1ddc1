"""Moving libraries as one file: `rvlab skills export ARCHIVE` / `rvlab skills import ARCHIVE`.

An archive is a gzipped tar of `rvlab-library/library.json` and `rvlab-library/skills/<name>/v<N>.(py|json)`
(no index: it is rebuilt). Import never extracts to disk: members are read into memory one by one and
only regular files at the expected paths, of sane size, are considered, so an archive cannot write
outside the library (no `../`, links or devices). Imported code goes through the same parse (and sandbox
policy) checks as `skills add`, and merges: identical code already stored under that name is skipped,
new code becomes the next local version, so nothing on either side is overwritten.
"""

from __future__ import annotations

import json
import os
import tarfile
import tempfile
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

from rvlab.library import dirlayout
from rvlab.library.errors import InvalidSkill, LibraryError, SidecarError
from rvlab.library.records import Provenance, SkillRecord
from rvlab.library.skillfile import parse_skill, sha256_text, valid_name

if TYPE_CHECKING:
    from rvlab.library.store import SkillLibrary

ARCHIVE_ROOT = "rvlab-library"
MAX_MEMBER_BYTES = 1_000_000
MAX_MEMBERS = 200_000

PolicyCheck = Callable[[str], list[str]]
"""Returns the reasons a source does not compile under the sandbox policy (empty: fine)."""


@dataclass
class ImportReport:
    archive: str
    added: list[str] = field(default_factory=list)  # local refs created
    skipped: list[dict[str, str]] = field(default_factory=list)  # identical code already stored
    refused: list[dict[str, str]] = field(default_factory=list)  # unreadable or not allowed

    def to_dict(self) -> dict[str, Any]:
        return {"archive": self.archive, "added": self.added, "skipped": self.skipped, "refused": self.refused}


def export_library(library: "SkillLibrary", archive: Path) -> tuple[int, int]:
    """Write every version (code and sidecar) to `archive` atomically; returns (skills, versions)."""
    archive = Path(archive)
    names = library.names()
    count = 0
    fd, tmp = tempfile.mkstemp(prefix=".tmp-export-", suffix=".tar.gz", dir=archive.parent)
    try:
        with os.fdopen(fd, "wb") as fh, tarfile.open(fileobj=fh, mode="w:gz") as tar:
            manifest = library.root / dirlayout.LIBRARY_FILE
            if manifest.is_file():
                tar.add(manifest, arcname=f"{ARCHIVE_ROOT}/{dirlayout.LIBRARY_FILE}", recursive=False)
            for name in names:
                for version in library.versions(name):
                    for path in (dirlayout.code_path(library.root, name, version),
                                 dirlayout.sidecar_path(library.root, name, version)):
                        if path.is_file():
                            tar.add(path, arcname=f"{ARCHIVE_ROOT}/{dirlayout.SKILLS_DIR}/{name}/{path.name}",
                                    recursive=False)
                    count += 1
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, archive)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return len(names), count


def _member_key(member_name: str) -> tuple[str, int, str] | None:
    """`[prefix/]skills/<name>/v<N>.<ext>` -> (name, N, ext); anything else -> None."""
    parts = [p for p in member_name.replace("\\", "/").split("/") if p not in ("", ".")]
    if len(parts) == 4 and parts[1] == dirlayout.SKILLS_DIR:
        parts = parts[1:]
    if len(parts) != 3 or parts[0] != dirlayout.SKILLS_DIR or ".." in parts:
        return None
    m = dirlayout.VERSION_FILE_RE.match(parts[2])
    if not m or not valid_name(parts[1]):
        return None
    return parts[1], int(m.group(1)), m.group(2)


def read_archive(archive: Path) -> tuple[dict[tuple[str, int], dict[str, bytes]], list[dict[str, str]]]:
    """The skill files in an archive, in memory, plus the members refused while reading."""
    files: dict[tuple[str, int], dict[str, bytes]] = {}
    refused: list[dict[str, str]] = []
    try:
        tar = tarfile.open(archive, mode="r:*")
    except (tarfile.TarError, OSError, EOFError) as exc:
        raise LibraryError(f"{archive} is not a readable .tar.gz archive: {exc}") from None
    with tar:
        try:
            for n, member in enumerate(tar):
                if n >= MAX_MEMBERS:
                    raise LibraryError(f"{archive}: more than {MAX_MEMBERS} members; not a skill library archive")
                key = _member_key(member.name)
                if key is None:
                    continue  # library.json, directories, anything unexpected
                if not member.isreg():
                    refused.append({"member": member.name, "reason": "not a regular file"})
                    continue
                if member.size > MAX_MEMBER_BYTES:
                    refused.append({"member": member.name, "reason": f"larger than {MAX_MEMBER_BYTES} bytes"})
                    continue
                fh = tar.extractfile(member)
                if fh is None:
                    continue
                files.setdefault(key[:2], {})[key[2]] = fh.read(MAX_MEMBER_BYTES + 1)
        except (tarfile.TarError, OSError, EOFError, zlib.error) as exc:
            raise LibraryError(f"{archive} is damaged: {exc}") from None
    return files, refused


def _imported_record(sidecar: bytes | None) -> tuple[Provenance, Any, tuple[int, int]]:
    """Provenance (marked imported, the original kept), last verification and counts from a sidecar."""
    if sidecar is None:
        return Provenance(source="imported"), None, (0, 0)
    try:
        record = SkillRecord.from_dict(json.loads(sidecar.decode("utf-8")))
    except (UnicodeDecodeError, ValueError, SidecarError):
        return Provenance(source="imported", extra={"note": "archive sidecar was damaged"}), None, (0, 0)
    prov = record.provenance
    prov.extra.setdefault("original_source", prov.source)
    prov.extra.setdefault("original_version", record.version)
    prov.source = "imported"
    return prov, record.last_verified, (record.uses, record.successes)


def import_library(library: "SkillLibrary", archive: Path, policy_check: PolicyCheck | None = None,
                   progress: Callable[[int, int], None] | None = None) -> ImportReport:
    """Merge an archive's skills into `library` (see the module docstring)."""
    archive = Path(archive)
    files, refused = read_archive(archive)
    report = ImportReport(archive=str(archive), refused=refused)
    touched: list[str] = []
    keys = sorted(files)
    for i, (name, version) in enumerate(keys):
        entry = files[(name, version)]
        where = f"{archive}:{name}/v{version}.py"
        code = entry.get("py")
        if code is None:
            report.refused.append({"member": f"{name}/v{version}.json", "reason": "sidecar without code"})
            continue
        try:
            source = code.decode("utf-8")
            parsed = parse_skill(source, where)
        except (UnicodeDecodeError, InvalidSkill) as exc:
            report.refused.append({"member": where, "reason": str(exc)})
            continue
        if parsed.name != name:
            report.refused.append({"member": where, "reason": f"its SKILL_METADATA names {parsed.name!r}"})
            continue
        if policy_check is not None:
            errors = policy_check(source)
            if errors:
                report.refused.append({"member": where, "reason": "sandbox policy: " + "; ".join(errors)})
                continue
        sha = sha256_text(source)
        existing = [r for r in library.records(name) if r.sha256 == sha]
        if existing:
            report.skipped.append({"member": where, "reason": f"identical to {existing[0].ref}"})
            continue
        prov, verified, counts = _imported_record(entry.get("json"))
        prov.extra.setdefault("imported_from", archive.name)
        prov.extra["imported_at"] = time.time()
        record = library.add(source, prov, verified=verified, index=False, counts=counts, where=where)
        report.added.append(record.ref)
        touched.append(name)
        if progress:
            progress(i + 1, len(keys))
    if touched:
        library.sync_index(sorted(set(touched)))
    return report
