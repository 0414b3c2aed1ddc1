"""A wheel (`pip install .`, not editable) carries the scenes, prompts and seed skills and works as the editable
install does (issue 16: a wheel held none of them and `rvlab scene list` died)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from setuptools import find_packages

ROOT = Path(__file__).resolve().parent.parent
SOURCES = ("pyproject.toml", "README.md", "rvlab", "scenes", "prompts", "skills")


def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))


def test_every_package_under_rvlab_is_listed_in_pyproject() -> None:
    """Mapping the data folders needs an explicit package list; a new subpackage must be added to it."""
    listed = set(_pyproject()["tool"]["setuptools"]["packages"])
    found = set(find_packages(str(ROOT), include=["rvlab", "rvlab.*"]))
    assert found - listed == set(), f"add to [tool.setuptools] packages in pyproject.toml: {sorted(found - listed)}"
    mapped = set(_pyproject()["tool"]["setuptools"]["package-dir"])
    assert listed - found == mapped  # the rest are the data folders, each mapped to its top-level folder
    for package, folder in _pyproject()["tool"]["setuptools"]["package-dir"].items():
        assert (ROOT / folder).is_dir(), (package, folder)


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The project built to a wheel from a copy of its sources and installed (no deps) into a target dir."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    for name in SOURCES:
        path = ROOT / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "_data"))
        else:
            src.mkdir(exist_ok=True)
            shutil.copy2(path, src / name)
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run([*pip, "wheel", "--no-deps", "--no-build-isolation", "-w", str(tmp / "dist"), str(src)],
                   check=True, capture_output=True, text=True, timeout=300)
    (wheel,) = (tmp / "dist").glob("rvlab-*.whl")
    target = tmp / "target"
    subprocess.run([*pip, "install", "--no-deps", "--no-index", "--target", str(target), str(wheel)],
                   check=True, capture_output=True, text=True, timeout=300)
    return target


def _run(target: Path, *args: str, home: Path) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith("RVLAB_")}
    env |= {"PYTHONPATH": str(target), "XDG_CONFIG_HOME": str(home / "config"), "RVLAB_HOME": str(home)}
    # from an unrelated directory, so the checkout is not on sys.path
    return subprocess.run(list(args), capture_output=True, text=True, timeout=300, env=env, cwd=home)


def test_the_wheel_holds_scenes_prompts_and_seed_skills(installed: Path, tmp_path: Path) -> None:
    data = installed / "rvlab" / "_data"
    for folder in ("scenes", "scenes/suites", "prompts", "prompts/examples", "skills"):
        shipped = sorted(p.name for p in (data / folder).iterdir() if p.is_file() and p.suffix in (".toml", ".txt", ".py"))
        source = sorted(p.name for p in (ROOT / folder).iterdir() if p.is_file() and p.suffix in (".toml", ".txt", ".py"))
        assert shipped == source, folder
    probe = ("import rvlab, rvlab.config as c; from rvlab.agents import prompts; "
             "print(rvlab.__file__); print(c.REPO_ROOT); print(prompts.template_path('planner'))")
    out = _run(installed, sys.executable, "-c", probe, home=tmp_path)
    assert out.returncode == 0, out.stderr
    module, root, planner = out.stdout.splitlines()
    assert Path(module).is_relative_to(installed), module  # the wheel's copy, not the checkout
    assert Path(root) == data.resolve() and Path(planner) == data.resolve() / "prompts" / "planner.txt"


def test_rvlab_scene_list_and_skills_list_from_the_wheel(installed: Path, tmp_path: Path) -> None:
    script = installed / "bin" / "rvlab"
    out = _run(installed, sys.executable, str(script), "scene", "list", home=tmp_path)
    assert out.returncode == 0, out.stderr
    for scene in ("tabletop", "six_cubes", "cubes_and_cylinders"):
        assert scene in out.stdout
    out = _run(installed, sys.executable, str(script), "skills", "list", "--json", home=tmp_path)
    assert out.returncode == 0, out.stderr
    import json

    names = {s["name"] for s in json.loads(out.stdout)["skills"]}
    assert names == {p.stem for p in (ROOT / "skills").glob("*.py") if not p.name.startswith("_")}
