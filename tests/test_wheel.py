"""The built wheel installs one top-level name, ``glasscore``.

``evaluation/`` and ``plugin/`` are folders of the repo, mapped into the ``glasscore``
namespace (``pyproject.toml``, ``[tool.setuptools.package-dir]``): generic top-level
names would collide with other code in shared environments such as CloudCompare's.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> zipfile.ZipFile:
    # Build from a copy, so the build leaves nothing (build/, *.egg-info) in the checkout.
    src = tmp_path_factory.mktemp("src")
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    for name in ("glasscore", "evaluation", "plugin", "sample_data"):
        shutil.copytree(ROOT / name, src / name,
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    dist = tmp_path_factory.mktemp("dist")
    subprocess.run([sys.executable, "-m", "pip", "wheel", str(src), "--no-deps",
                    "--no-build-isolation", "-q", "-w", str(dist)], check=True,
                   capture_output=True, timeout=300)
    (whl,) = dist.glob("glasscore-*.whl")
    return zipfile.ZipFile(whl)


def test_only_top_level_name_is_glasscore(wheel: zipfile.ZipFile) -> None:
    names = wheel.namelist()
    top = {n.split("/")[0] for n in names}
    packages = {t for t in top if not t.endswith((".dist-info", ".data"))}
    assert packages == {"glasscore"}
    (info,) = [t for t in top if t.endswith(".dist-info")]
    assert wheel.read(f"{info}/top_level.txt").decode().split() == ["glasscore"]


def test_front_ends_and_evaluation_are_inside_the_namespace(wheel: zipfile.ZipFile) -> None:
    names = set(wheel.namelist())
    for path in ("glasscore/evaluation/cli.py", "glasscore/evaluation/simulate/scan.py",
                 "glasscore/evaluation/suites/default.json", "glasscore/viewer/cli.py",
                 "glasscore/cloudcompare/plugin.py", "glasscore/cloudcompare/batch.py",
                 "glasscore/cloudcompare/icon.png", "glasscore/physics/walls.py",
                 "glasscore/thesis/candidates.py", "glasscore/io/las.py",
                 "glasscore/sample_data/office/office.laz",
                 "glasscore/sample_data/office/office.scanner.txt"):
        assert path in names, path
    # Every Python file of the three folders is in the wheel, under glasscore/.
    for folder, prefix in (("glasscore", "glasscore"), ("evaluation", "glasscore/evaluation"),
                           ("plugin/viewer", "glasscore/viewer"),
                           ("plugin/cloudcompare", "glasscore/cloudcompare")):
        for py in (ROOT / folder).rglob("*.py"):
            rel = py.relative_to(ROOT / folder).as_posix()
            assert f"{prefix}/{rel}" in names, f"{folder}/{rel} is missing from the wheel"


def test_entry_points_name_the_namespace(wheel: zipfile.ZipFile) -> None:
    (info,) = {n.split("/")[0] for n in wheel.namelist() if ".dist-info/" in n}
    text = wheel.read(f"{info}/entry_points.txt").decode()
    targets = [line.split("=", 1)[1].strip() for line in text.splitlines() if "=" in line]
    assert targets and all(t.startswith("glasscore.") for t in targets), targets
    assert "glasscore.console:eval_main" in targets and "glasscore.console:main" in targets
    assert "glasscore.cloudcompare.plugin:GlassCorePlugin" in targets
