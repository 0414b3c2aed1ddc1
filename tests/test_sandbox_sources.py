"""rvlab.sandbox.sources: the seed directory is the library's, the sandbox loads without the library, and
`rvlab exec` hands the sandbox the library before the seeds (rvlab.library.commands.exec_skill_source)."""

from __future__ import annotations

import subprocess
import sys

from rvlab.config import REPO_ROOT
from rvlab.library.commands import exec_skill_source
from rvlab.library.store import default_seed_dir
from rvlab.sandbox.sources import ChainSkillSource, DirectorySkillSource, seed_skills_dir


def test_seed_skills_dir_is_the_librarys_seed_dir() -> None:
    assert seed_skills_dir() == default_seed_dir() == REPO_ROOT / "skills"


def test_importing_the_sandbox_does_not_load_the_library() -> None:
    code = ("import sys, rvlab.sandbox.runner, rvlab.sandbox.sources\n"
            "print(sorted(m for m in sys.modules if m.startswith('rvlab.library')))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


class _Unopenable:
    @property
    def library_dir(self):
        raise OSError("no such library")


def test_an_unopenable_library_falls_back_to_the_seeds() -> None:
    source = exec_skill_source(_Unopenable())
    assert isinstance(source, DirectorySkillSource) and source.directory == default_seed_dir()
    assert "pick_and_place_cube" in source.names()


def test_the_library_comes_before_the_seeds(tmp_path) -> None:
    from rvlab.config import Settings

    settings = Settings(home=str(tmp_path))
    source = exec_skill_source(settings)
    assert isinstance(source, ChainSkillSource)
    assert isinstance(source.sources[-1], DirectorySkillSource) and source.sources[-1].directory == default_seed_dir()
