"""Packaging: the sdist holds what its tests need and collects them; the wheel is typed; one version.

The build runs the project's own build backend (setuptools, as ``[build-system]`` requires it)
on a copy of the source tree without caches or build leftovers, as a fresh clone would be.
Getting that backend may need the package index: without it the tests skip and say so.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import pytest

import motionstyle

pytestmark = pytest.mark.slow  # builds the sdist and the wheel

ROOT = Path(__file__).resolve().parents[1]
# what a fresh clone has not: caches, virtual environments, build output (see .gitignore)
_LEFT_OUT = {".git", ".mypy_cache", ".ruff_cache", ".pytest_cache", ".hypothesis", "__pycache__", ".venv",
             ".ci-venv", "build", "dist", "node_modules"}
_BUILD = "import sys, setuptools.build_meta as backend\nprint(getattr(backend, sys.argv[1])(sys.argv[2]))\n"


def _ignore(folder: str, names: list[str]) -> set[str]:
    top = Path(folder) == ROOT
    return {n for n in names if n in _LEFT_OUT or n.endswith(".egg-info") or (top and n in {"demo", "out"})}


def _build_requirements() -> list[str]:
    text = (ROOT / "pyproject.toml").read_text()
    block = re.search(r"^\[build-system\]\s*\nrequires\s*=\s*\[([^\]]*)\]", text, re.M)
    assert block, "pyproject.toml has no [build-system] requires"
    return re.findall(r'"([^"]+)"', block.group(1))


def _installed(requirement: str) -> bool:
    """Whether an installed distribution satisfies ``requirement``."""
    from importlib.metadata import PackageNotFoundError, version

    from packaging.requirements import Requirement  # a dependency of pytest

    req = Requirement(requirement)
    try:
        return req.specifier.contains(version(req.name), prereleases=True)
    except PackageNotFoundError:
        return False


def _run(args: list[str], cwd: Path, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> dict[str, Path]:
    """The sdist built from a clean copy of the tree, unpacked, and the wheel built from it."""
    if not (ROOT / "pyproject.toml").exists():
        pytest.skip(f"no source tree at {ROOT}")
    work = tmp_path_factory.mktemp("packaging")
    env = dict(os.environ)
    requirements = _build_requirements()
    if not all(map(_installed, requirements)):  # as build isolation would: the backend in a folder of its own
        backend = work / "backend"
        got = _run([sys.executable, "-m", "pip", "install", "--quiet", "--disable-pip-version-check", "--target",
                    str(backend), *requirements], cwd=work)
        if got.returncode != 0:
            last = (got.stderr.strip().splitlines() or ["(no message)"])[-1]
            pytest.skip(f"building needs {', '.join(requirements)}, which is not installed and pip could not "
                        f"install (no network or package index?): {last}")
        env["PYTHONPATH"] = str(backend)
    source = work / "source"
    shutil.copytree(ROOT, source, ignore=_ignore)
    out = work / "dist"
    got = _run([sys.executable, "-c", _BUILD, "build_sdist", str(out)], cwd=source, env=env)
    assert got.returncode == 0, got.stderr
    sdist = out / got.stdout.strip().splitlines()[-1]
    with tarfile.open(sdist) as archive:
        archive.extractall(work / "unpacked", filter="data")
    (unpacked,) = (work / "unpacked").iterdir()
    got = _run([sys.executable, "-c", _BUILD, "build_wheel", str(out)], cwd=unpacked, env=env)
    assert got.returncode == 0, got.stderr
    return {"sdist": sdist, "unpacked": unpacked, "wheel": out / got.stdout.strip().splitlines()[-1]}


def test_sdist_has_the_tests_their_helpers_and_the_docs(built):
    unpacked = built["unpacked"]
    present = {p.relative_to(unpacked).as_posix() for p in unpacked.rglob("*") if p.is_file()}
    tests = {p.relative_to(ROOT).as_posix() for p in (ROOT / "tests").glob("*.py")}
    assert {"tests/conftest.py", "tests/make_fixtures.py", "tests/fuzzing.py", "tests/test_packaging.py"} <= tests
    linked = set(re.findall(r"\((docs/[^)\s#]+)", (ROOT / "README.md").read_text()))
    assert "docs/architecture.md" in linked
    wanted = tests | linked | {"LICENSE", "README.md", "CHANGELOG.md", "pyproject.toml", "src/motionstyle/py.typed",
                               "src/motionstyle/render/viewer.html", "src/motionstyle/io/npz.py"}
    assert not wanted - present, f"missing from the sdist: {sorted(wanted - present)}"
    assert not [p for p in present if "__pycache__" in p or p.endswith((".pyc", ".nbi", ".nbc"))]


def test_unpacked_sdist_collects_its_tests_against_the_installed_package(built):
    unpacked = built["unpacked"]
    # conftest.py insists on the real data under CI; collecting needs none of it
    env = {k: v for k, v in os.environ.items() if k not in {"CI", "PYTHONPATH"}}
    got = _run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider", "tests"],
               cwd=unpacked, env=env)
    assert got.returncode == 0, got.stdout[-3000:] + got.stderr[-3000:]
    collected = {line.split("::")[0] for line in got.stdout.splitlines() if "::" in line}
    expected = {f"tests/{p.name}" for p in (unpacked / "tests").glob("test_*.py")}  # all: see the test above
    assert expected <= collected, f"not collected: {sorted(expected - collected)}"
    assert re.search(r"^(\d+) tests? collected", got.stdout, re.M)


def test_wheel_is_typed_and_the_version_is_in_one_place(built):
    with zipfile.ZipFile(built["wheel"]) as wheel:
        names = set(wheel.namelist())
        (metadata,) = [n for n in names if n.endswith(".dist-info/METADATA")]
        meta = wheel.read(metadata).decode()
    assert {"motionstyle/py.typed", "motionstyle/render/viewer.html", "motionstyle/io/npz.py"} <= names
    assert not [n for n in names if n.startswith("tests/")]
    assert re.search(rf"^Version: {re.escape(motionstyle.__version__)}$", meta, re.M)
    assert built["sdist"].name == f"motionstyle-{motionstyle.__version__}.tar.gz"
    assert "Classifier: Typing :: Typed" in meta and re.search(r"^Keywords: .*bvh", meta, re.M)
    assert "License-Expression: MIT" in meta
    sources = [p for p in (ROOT / "src").rglob("*.py") if motionstyle.__version__ in p.read_text()]
    assert [p.name for p in sources] == ["options.py"]  # the one place; pyproject reads it from there
