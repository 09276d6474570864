"""The wheels the build backend makes: skillweave-gymnasium.pth at the root (purelib), listed in RECORD.

Builds from a copy of the project (the backend writes build/ and *.egg-info next to its sources), with the
backend pip calls for `pip install .` (build_wheel) and `pip install -e .` (build_editable, PEP 660); then
installs the wheel into a throwaway environment and uninstalls it again.
"""

import base64
import csv
import hashlib
import io
import os
import shutil
import subprocess
import sys
import sysconfig
import textwrap
import venv
import zipfile
from pathlib import Path

import pytest

import skillweave

ROOT = Path(skillweave.__file__).resolve().parents[2]
PTH = "skillweave-gymnasium.pth"
HOOK = "_skillweave_gymnasium_hook.py"

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def wheels(tmp_path_factory) -> dict[str, Path]:
    project = tmp_path_factory.mktemp("project")
    for name in ("pyproject.toml", "setup.py", "MANIFEST.in", "README.md"):
        shutil.copy(ROOT / name, project)
    shutil.copytree(ROOT / "src", project / "src", ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    dist = project / "dist"
    code = textwrap.dedent(f"""
        from setuptools import build_meta
        wheel = build_meta.build_wheel({str(dist)!r})
        editable = build_meta.build_editable({str(dist)!r})
        print("BUILT", wheel, editable)  # the backend logs to stdout too
    """)
    r = subprocess.run([sys.executable, "-c", code], cwd=project, capture_output=True, text=True, timeout=300,
                       check=False)
    assert r.returncode == 0, r.stderr[-3000:]
    (built,) = [line.split()[1:] for line in r.stdout.splitlines() if line.startswith("BUILT ")]
    wheel, editable = built
    return {"wheel": dist / wheel, "editable": dist / editable}


def _record(whl: zipfile.ZipFile) -> dict[str, str]:
    (name,) = [n for n in whl.namelist() if n.endswith(".dist-info/RECORD")]
    return {row[0]: row[1] for row in csv.reader(io.StringIO(whl.read(name).decode())) if row}


def _sha256(data: bytes) -> str:
    return "sha256=" + base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()


@pytest.mark.parametrize("kind", ["wheel", "editable"])
def test_pth_sits_at_the_wheel_root_and_in_its_record(wheels, kind):
    with zipfile.ZipFile(wheels[kind]) as whl:
        record = _record(whl)
        data = whl.read(PTH)
        assert data == (ROOT / "src" / PTH).read_bytes()
        assert record[PTH] == _sha256(data)
        # every file of the archive is listed with its hash (pip checks them when installing)
        for name in whl.namelist():
            if not name.endswith("RECORD"):
                assert record[name] == _sha256(whl.read(name)), name
        if kind == "wheel":
            assert HOOK in whl.namelist() and "skillweave/envs/__init__.py" in whl.namelist()
        else:  # the editable wheel puts src/ on sys.path, where the hook module lies
            (editable_pth,) = [n for n in whl.namelist() if n.startswith("__editable__")]
            assert whl.read(editable_pth).decode().strip() == str(Path(wheels[kind]).parents[1] / "src")
            assert editable_pth < PTH  # site reads .pth files sorted: src/ is on the path before the hook imports


def test_installed_wheel_registers_ids_and_uninstall_removes_the_pth(wheels, tmp_path):
    venv.create(tmp_path / "env", with_pip=False, symlinks=True)
    python = tmp_path / "env" / "bin" / "python"
    pip = [sys.executable, "-m", "pip", "--python", str(python), "--disable-pip-version-check", "-q"]
    # a PYTHONPATH with the source tree would show pip skillweave as installed already (its egg-info)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    r = subprocess.run([*pip, "install", "--no-deps", "--no-index", str(wheels["wheel"])], capture_output=True,
                       text=True, env=env, timeout=300, check=False)
    assert r.returncode == 0, r.stderr[-3000:]
    site = Path(subprocess.check_output([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                                        text=True).strip())
    assert (site / PTH).is_file() and (site / HOOK).is_file()
    (site / "outer-packages.pth").write_text(sysconfig.get_path("purelib") + "\n")  # gymnasium, numpy, ...
    r = subprocess.run([str(python), "-c", "import gymnasium as gym, skillweave; print(skillweave.__file__); "
                        "print(gym.spec('skillweave/GearAssembly-v0').entry_point)"],
                       capture_output=True, text=True, env=env, timeout=120, check=False)
    assert r.returncode == 0, r.stderr
    where, entry = r.stdout.split()
    assert Path(where).is_relative_to(site) and entry == "skillweave.tasks.gear.env:GearAssemblyEnv"
    r = subprocess.run([*pip, "uninstall", "-y", "skillweave"], capture_output=True, text=True, env=env,
                       timeout=300, check=False)
    assert r.returncode == 0, r.stderr[-3000:]
    assert not (site / PTH).exists() and not (site / HOOK).exists()
