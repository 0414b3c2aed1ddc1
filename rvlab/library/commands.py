"""`rvlab skills ...`: thin handlers over SkillLibrary; output for people, or JSON with `--json`.

Exit status: 0 success, 1 the operation failed (message on stderr), 2 usage errors (raised as the CLI's
UsageError: a missing file, bad --kwargs) or the library in use by another process (as for `--auto`).
Progress of long work goes to stderr so stdout stays parseable.
"""

from __future__ import annotations

import argparse
import functools
import json
import shutil
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

from rvlab.library.errors import InvalidSkill, LibraryError, LibraryLocked
from rvlab.library.records import Provenance, SkillRecord
from rvlab.library.store import SkillLibrary
from rvlab.textsafe import terminal_text

if TYPE_CHECKING:
    from rvlab.sandbox.sources import SkillSource

Handler = Callable[[argparse.Namespace, Any], int]


def _usage(message: str) -> Exception:
    from rvlab.usage import UsageError

    return UsageError(message)


def _say(text: str, file: Any = None, flush: bool = False) -> None:
    """Print for a person: skill names, descriptions, code, errors and paths come from skill files, models and
    runs, so control characters in them are shown as escapes, never sent to the terminal."""
    print(terminal_text(text), file=file, flush=flush)


def _err(message: str) -> None:
    _say(f"rvlab: error: {message}", file=sys.stderr)


def _progress(message: str) -> None:
    _say(message, file=sys.stderr, flush=True)


def _emit(data: Any) -> None:
    print(json.dumps(data, indent=2, default=str))


def _warn_problems(lib: SkillLibrary | None) -> None:
    if lib is not None:
        for problem in lib.problems:
            _say(f"rvlab: warning: {problem}", file=sys.stderr)


def _command(precheck: Callable[[argparse.Namespace], None] | None = None):
    """Check the arguments (usage errors before anything is touched), open the library, run the handler,
    and turn library errors into a message with exit status 1; a library another process holds is 2, the
    status a run gives for the same thing."""

    def wrap(fn: Callable[[argparse.Namespace, Any, SkillLibrary], int]) -> Handler:
        @functools.wraps(fn)
        def handler(args: argparse.Namespace, settings: Any) -> int:
            if precheck is not None:
                precheck(args)
            lib = None
            try:
                lib = SkillLibrary.from_settings(settings)
                return fn(args, settings, lib)
            except LibraryLocked as exc:
                _err(str(exc))
                return exc.exit_status
            except LibraryError as exc:
                _err(str(exc))
                return 1
            finally:
                _warn_problems(lib)
                if lib is not None:
                    lib.close()

        return handler

    return wrap


def _short(text: str, width: int) -> str:
    return text if len(text) <= width else text[: width - 1] + "…"


def _record_json(lib: SkillLibrary, record: SkillRecord) -> dict[str, Any]:
    data = record.to_dict()
    data["status"] = record.status
    data["versions"] = lib.versions(record.name)
    return data


# -- reading --------------------------------------------------------------------------------------------


@_command()
def cmd_skills_list(args: argparse.Namespace, settings: Any, lib: SkillLibrary) -> int:
    records = lib.list()
    if getattr(args, "json", False):
        _emit({"library": str(lib.root), "skills": [_record_json(lib, r) for r in records]})
        return 0
    if not records:
        _say(f"no skills in {lib.root}")
        return 0
    rows = [tuple(terminal_text(cell, keep="") for cell in (  # escaped before measuring: widths count escapes
        r.name, f"v{r.version}" + (f"/{len(lib.versions(r.name))}" if len(lib.versions(r.name)) > 1 else ""),
        r.status, f"{r.successes}/{r.uses}", ",".join(r.tags), r.description)) for r in records]
    widths = [max(len(h), *(len(row[i]) for row in rows)) for i, h in enumerate(("NAME", "VER", "STATUS", "OK/USES", "TAGS"))]
    widths[4] = min(widths[4], 24)
    header = ("NAME", "VER", "STATUS", "OK/USES", "TAGS", "DESCRIPTION")
    # the description gets what the terminal has left (COLUMNS, or 100 when not a terminal), at least 20;
    # in a narrow terminal the tags give way first
    columns = shutil.get_terminal_size((100, 24)).columns
    overflow = sum(widths) + 2 * len(widths) + 20 - columns
    if overflow > 0:
        widths[4] = max(8, widths[4] - overflow)
    description = max(20, columns - sum(widths) - 2 * len(widths))
    _say("  ".join(h.ljust(w) for h, w in zip(header, widths)) + "  " + header[5])
    for row in rows:
        cells = [_short(c, w).ljust(w) for c, w in zip(row[:5], widths)]
        _say("  ".join(cells) + "  " + _short(row[5], description))
    _say(f"{len(records)} skills in {lib.root}")
    return 0


def _check_ref(args: argparse.Namespace) -> None:
    """A NAME[@V] that is no skill reference at all is a usage error (exit 2); a well-formed one the library
    does not hold stays a library error (exit 1)."""
    from rvlab.library.errors import SkillNotFound
    from rvlab.library.refs import parse_ref

    try:
        parse_ref(args.name)
    except SkillNotFound as exc:
        raise _usage(f"NAME[@V]: {exc}") from None


@_command(_check_ref)
def cmd_skills_show(args: argparse.Namespace, settings: Any, lib: SkillLibrary) -> int:
    record = lib.get(args.name)
    source = lib.read_source(record.name, record.version)
    from rvlab.library import dirlayout

    path = dirlayout.code_path(lib.root, record.name, record.version)
    if getattr(args, "json", False):
        data = _record_json(lib, record)
        data.update({"path": str(path), "source": source})
        _emit(data)
        return 0
    prov = record.provenance
    kwargs = ", ".join(k.name + ("" if k.required else "=" + (k.default_source or json.dumps(k.default)))
                       for k in record.kwargs) + (", **kwargs" if record.accepts_any_kwargs else "")
    lines = [
        f"{record.ref}  ({record.status}; versions {', '.join(map(str, lib.versions(record.name)))})",
        f"  description: {record.description}",
        f"  tags:        {', '.join(record.tags) or '-'}",
        f"  kwargs:      {kwargs or '-'}",
        f"  calls:       {', '.join(record.calls) or '-'}",
        f"  uses:        {record.uses} ({record.successes} succeeded)",
        f"  provenance:  {prov.source}" + (f", task {prov.task!r}" if prov.task else "")
        + (f", verdict {prov.verdict}" if prov.verdict else "")
        + (f" ({prov.confidence:.2f})" if isinstance(prov.confidence, (int, float)) else "")
        + (f", model {prov.model}" if prov.model else "")
        + (f", scene {prov.scene}" if prov.scene else "") + (f" seed {prov.seed}" if prov.seed is not None else "")
        + f", {time.strftime('%Y-%m-%d %H:%M', time.localtime(prov.timestamp))}",
    ]
    if record.last_verified:
        lv = record.last_verified
        lines.append(f"  verified:    {'passed' if lv.ok else 'FAILED'} "
                     f"{time.strftime('%Y-%m-%d %H:%M', time.localtime(lv.time))}"
                     + (f" on {lv.scene}" if lv.scene else "") + (f" seed {lv.seed}" if lv.seed is not None else "")
                     + (f": {lv.error}" if lv.error else ""))
    lines += [f"  sha256:      {record.sha256}", f"  file:        {path}", "", source.rstrip()]
    _say("\n".join(lines))
    return 0


def _check_search(args: argparse.Namespace) -> None:
    if args.k is not None and args.k < 1:
        raise _usage("-k must be at least 1")
    if not str(args.query).strip():
        raise _usage('QUERY is empty; say what the skill should do, e.g. rvlab skills search "stack two cubes"')


def _load_embedder(lib: SkillLibrary) -> None:
    """The model takes seconds to load (tens on a busy machine): say so instead of sitting silent."""
    embedder = lib.embedder
    if getattr(embedder, "loaded", True):
        return
    _progress("loading the embedding model (all-MiniLM-L6-v2; once per process) ...")
    started = time.perf_counter()
    embedder.load()
    _progress(f"embedding model loaded in {time.perf_counter() - started:.1f} s")


@_command(_check_search)
def cmd_skills_search(args: argparse.Namespace, settings: Any, lib: SkillLibrary) -> int:
    k = args.k if args.k is not None else max(1, settings.loop.top_k)
    _load_embedder(lib)
    hits = lib.search(args.query, k)
    if getattr(args, "json", False):
        _emit({"query": args.query, "results": [h.to_dict() for h in hits]})
        return 0
    if not hits:
        _say("no matching skills")
    for i, h in enumerate(hits, 1):
        tags = f"  [{', '.join(h.tags)}]" if h.tags else ""
        _say(f"{i}. {h.name}@{h.version}  {h.score:.3f}  {h.description}{tags}")
    return 0


@_command()
def cmd_skills_deps(args: argparse.Namespace, settings: Any, lib: SkillLibrary) -> int:
    from rvlab.library.deps import call_tree, render_tree

    tree = call_tree(lib, args.name)
    if getattr(args, "json", False):
        _emit(tree.to_dict())
    else:
        _say("\n".join(render_tree(tree)))
    problems = tree.problems()
    return 1 if any(p.endswith("missing") for p in problems) else 0


# -- writing --------------------------------------------------------------------------------------------


def _read_skill_file(file: str) -> str:
    """The file to store, strictly UTF-8; missing, unreadable or too big is a usage error, checked before
    more than the biggest skill is read (`rvlab exec` reads the same way)."""
    from rvlab.sandbox.commands import read_skill_bytes

    data = read_skill_bytes(file)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise _usage(f"cannot read {file}: {exc}") from None


def _parse_kwargs(text: str) -> dict[str, Any]:
    from rvlab.sandbox.commands import parse_kwargs  # one parser (and one message) for every --kwargs

    return parse_kwargs(text)


def _check_add(args: argparse.Namespace) -> None:
    _read_skill_file(args.file)
    _parse_kwargs(getattr(args, "kwargs", "{}"))


@_command(_check_add)
def cmd_skills_add(args: argparse.Namespace, settings: Any, lib: SkillLibrary) -> int:
    from rvlab.library.skillfile import parse_skill
    from rvlab.library.verification import Verifier, VerifyJob, policy_errors

    source = _read_skill_file(args.file)
    kwargs = _parse_kwargs(getattr(args, "kwargs", "{}"))
    as_json = getattr(args, "json", False)
    try:
        parsed = parse_skill(source, args.file)
    except InvalidSkill as exc:
        _err(f"not stored: {exc}")
        return 1
    errors = policy_errors(source)
    if errors:
        if as_json:
            _emit({"stored": False, "file": args.file, "reason": "policy", "errors": errors})
        _err(f"not stored: {args.file} does not compile under the sandbox policy:\n  " + "\n  ".join(errors))
        return 1
    lib.index  # open the index first: a library in use elsewhere fails before anything runs
    seed = settings.sim.seed
    verification = None
    if not args.no_verify:
        _progress(f"verifying {parsed.name} in the sandbox on a fresh {settings.sim.scene} scene"
                  + (f" (seed {seed})" if seed is not None else "") + " ...")
        with Verifier(lib, settings, seed) as verifier:
            verification = verifier.run(VerifyJob(parsed.name, source, kwargs))
        if not verification.ok:
            if as_json:
                _emit({"stored": False, "file": args.file, "reason": "verification",
                       "verification": verification.to_dict()})
            _err(f"not stored: {parsed.name} failed verification ({verification.ended}): {verification.error}")
            return 1
    before = {r.sha256: r.version for r in lib.records(parsed.name)}
    provenance = Provenance(source="imported", task=f"rvlab skills add {Path(args.file).name}",
                            scene=settings.sim.scene, seed=seed,
                            checks=[] if verification is None else [{"check": "sandbox_run", "ok": True,
                                                                     "ended": verification.ended}],
                            extra={"file": str(Path(args.file).resolve())})
    record = lib.add(source, provenance, verified=verification, where=args.file)
    duplicate = record.sha256 in before
    if as_json:
        _emit({"stored": True, "duplicate": duplicate, "name": record.name, "version": record.version,
               "status": record.status,
               "verification": verification.to_dict() if verification else None})
    elif duplicate:
        _say(f"{args.file} is identical to {record.ref}; nothing new stored"
              + (" (verification recorded)" if verification else ""))
    else:
        how = "verified" if verification else "not verified (--no-verify)"
        _say(f"stored {record.ref} ({how}) in {lib.root}")
    return 0


@_command()
def cmd_skills_rm(args: argparse.Namespace, settings: Any, lib: SkillLibrary) -> int:
    from rvlab.library.deps import callers
    from rvlab.library.store import parse_ref

    name, pinned = parse_ref(args.name)
    versions = lib.versions(name)
    last = pinned is None or versions == [pinned]  # after this, no version of the name is left
    users = callers(lib, name) if versions and last else []
    if users and not getattr(args, "force", False):
        _err(f"{name} is called by {', '.join(users)}; they would fail with 'no skill named {name}'. "
             "Remove those first, or give --force (it can be put back with `rvlab skills restore "
             f"{args.name}`)")
        return 1
    removed = lib.remove(args.name)
    refs = ", ".join(r.ref for r in removed) or args.name
    if users:
        _say(f"rvlab: warning: {', '.join(users)} call {name}, which is gone now", file=sys.stderr)
    _say(f"removed {refs} to the trash ({lib.root / 'trash'}); put it back with `rvlab skills restore "
          f"{args.name}`")
    return 0


@_command()
def cmd_skills_trash(args: argparse.Namespace, settings: Any, lib: SkillLibrary) -> int:
    from rvlab.library.trash import list_trash

    entries = list_trash(lib)
    if getattr(args, "json", False):
        _emit({"library": str(lib.root), "trash": [e.to_dict() for e in entries]})
        return 0
    for e in entries:
        _say(f"{e.name}  v{','.join(map(str, e.versions))}  removed {e.batch[:15]}  {e.path}")
    _say(f"{len(entries)} removed skill(s) in {lib.root / 'trash'}"
          + ("; put one back with `rvlab skills restore NAME[@V]`" if entries else ""))
    return 0


@_command()
def cmd_skills_restore(args: argparse.Namespace, settings: Any, lib: SkillLibrary) -> int:
    from rvlab.library.trash import restore

    restored = restore(lib, args.name)
    _say(f"restored {', '.join(r.ref for r in restored)} from the trash")
    return 0


def _check_export(args: argparse.Namespace) -> None:
    if not Path(args.archive).parent.is_dir():
        raise _usage(f"{Path(args.archive).parent}: no such directory")


@_command(_check_export)
def cmd_skills_export(args: argparse.Namespace, settings: Any, lib: SkillLibrary) -> int:
    from rvlab.library.archive import export_library

    archive = Path(args.archive)
    skills, versions = export_library(lib, archive)
    _say(f"exported {versions} versions of {skills} skills to {archive}")
    return 0


def _check_import(args: argparse.Namespace) -> None:
    import tarfile

    if not Path(args.archive).is_file():
        raise _usage(f"{args.archive}: no such file")
    try:
        is_archive = tarfile.is_tarfile(args.archive)
    except OSError as exc:
        raise _usage(f"{args.archive}: cannot be read ({exc.strerror or exc})") from None
    if not is_archive:
        raise _usage(f"{args.archive}: not a tar archive (gzip, bz2, xz or plain); give one written by "
                     "`rvlab skills export`")


@_command(_check_import)
def cmd_skills_import(args: argparse.Namespace, settings: Any, lib: SkillLibrary) -> int:
    from rvlab.library.archive import import_library
    from rvlab.library.verification import policy_errors

    archive = Path(args.archive)
    lib.index
    report = import_library(lib, archive, policy_check=policy_errors,
                            progress=lambda done, total: _progress(f"importing {done}/{total}"))
    for item in report.skipped:
        _say(f"skipped {item['member']}: {item['reason']}")
    for item in report.refused:
        _say(f"refused {item['member']}: {item['reason']}", file=sys.stderr)
    _say(f"imported {len(report.added)} versions" + (f": {', '.join(report.added)}" if report.added else "")
          + f"; {len(report.skipped)} already present, {len(report.refused)} refused")
    return 1 if report.refused else 0


@_command()
def cmd_skills_reindex(args: argparse.Namespace, settings: Any, lib: SkillLibrary) -> int:
    started = time.perf_counter()
    count = lib.reindex(progress=lambda done, total: _progress(f"indexed {done}/{total}"))
    seconds = time.perf_counter() - started
    where = lib.index_config().where
    if getattr(args, "json", False):
        _emit({"indexed": count, "seconds": round(seconds, 3), "index": where})
    else:
        _say(f"indexed {count} skills in {seconds:.2f} s ({where})")
    return 0


@_command()
def cmd_skills_doctor(args: argparse.Namespace, settings: Any, lib: SkillLibrary) -> int:
    from rvlab.library.doctor import run_doctor

    sources = [Path(p).expanduser() for p in getattr(args, "sources", None) or []]
    missing = [str(p) for p in sources if not p.exists()]
    if missing:
        raise _usage(f"--from: {', '.join(missing)} does not exist (give an export archive or a directory)")
    dry = getattr(args, "dry_run", False)
    if dry:
        from rvlab.library.doctor import dry_run_doctor

        report = dry_run_doctor(lib, runs_dirs=[settings.runs_dir], sources=sources)
    else:
        report = run_doctor(lib, runs_dirs=[settings.runs_dir], sources=sources)
    if getattr(args, "json", False):
        _emit(report.to_dict() | {"dry_run": dry})
    else:
        for f in report.findings:
            mark = ("would repair" if dry else "repaired") if f.repaired else "NEEDS ATTENTION"
            detail = f.detail.replace(f"{f.path}: ", "").replace(f" {f.path}", " it")  # the path is printed once
            _say(f"[{mark}] {f.kind}: {f.path}: {detail} -> {'would have: ' if dry else ''}{f.action}")
        state = "healthy" if report.healthy else "needs attention"
        _say(f"{report.skills} skills, {report.versions} versions, {report.indexed} indexed; "
              f"{len(report.findings)} findings; library {state}"
              + ("; dry run: nothing was changed (run without --dry-run to repair)" if dry else ""))
    return 0 if report.healthy else 1


# -- `rvlab exec`: the library behind skills.call ---------------------------------------------------------


def exec_skill_source(settings: Any) -> SkillSource:
    """What `skills.call` sees in `rvlab exec`: the stored library (a SkillLibrary is itself a SkillSource; a new
    library starts from the seed skills) before the repository's seed skills, or the seeds alone when the
    library cannot be opened. Made here, not in the sandbox: the sandbox is below the library."""
    from rvlab.library.store import default_seed_dir
    from rvlab.sandbox.sources import ChainSkillSource, DirectorySkillSource

    seeds = DirectorySkillSource(default_seed_dir())
    try:
        library = SkillLibrary.from_settings(settings)
    except Exception:  # noqa: BLE001 - unreadable library: the seeds still work
        return seeds
    return ChainSkillSource([library, seeds])


def cmd_exec(args: argparse.Namespace, settings: Any) -> int:
    """`rvlab exec SKILL.py` (`rvlab.sandbox.commands.cmd_exec`) with the library handed to the sandbox."""
    from rvlab.sandbox.commands import cmd_exec as sandbox_exec

    return sandbox_exec(args, settings, skills_for=exec_skill_source)
