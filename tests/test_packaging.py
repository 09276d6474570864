"""Packaging: fresh-interpreter checks of the entry points, the extras and what `skillweave list` imports."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import pytest

import skillweave
from skillweave.core.optional import MissingExtraError, require

SRC = Path(skillweave.__file__).resolve().parents[1]
PYPROJECT = SRC.parent / "pyproject.toml"
OPTIONAL = ("ray", "gpytorch", "miniball", "qpsolvers", "pyarrow", "h5py", "fastapi", "uvicorn",
            "pydantic", "websockets", "httpx", "playwright")


def _run(code: str, *args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    # The package under test, not whichever checkout the venv's editable install points at.
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")])}
    cmd = [sys.executable, *(["-c", textwrap.dedent(code)] if code else []), *args]
    return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout, check=False)


def test_list_does_not_import_torch():
    r = _run("""
        import sys
        from skillweave.cli import main
        assert main(["list"]) == 0
        print("torch" in sys.modules)
    """)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "False"
    assert "random-walk" in r.stdout


def test_python_m_skillweave_version():
    r = _run("", "-m", "skillweave", "--version")
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == f"skillweave {skillweave.__version__}"


def test_core_runs_without_any_extra():
    # Imports of the optional packages fail, as after `pip install .` without extras: the modules that
    # use them still import, a composer still runs on the random walk, and the data readers name the extra.
    r = _run(f"""
        import sys
        class Block:
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in {OPTIONAL!r}:
                    raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)  # as if absent
        sys.meta_path.insert(0, Block())
        import skillweave.cli, skillweave.sweep, skillweave.interact.policy, skillweave.data.convert
        import skillweave.data.lerobot, skillweave.data.robomimic, skillweave.data.video
        from skillweave.compose import Composer, ComposerConfig
        from skillweave.core import IdentityEncoder
        from skillweave.tasks.random_walk.env import RandomWalkEnv
        from skillweave.scoring.oracle import ProgressOracle
        from skillweave.tasks.random_walk.library import make_thesis_skills
        trace = Composer(make_thesis_skills(19), ProgressOracle(1, 20), IdentityEncoder(),
                         ComposerConfig(n_samples=4)).run(RandomWalkEnv(19), seed=0)
        print("composer", trace.success, trace.n_activations)
        from skillweave.core.optional import MissingExtraError
        from skillweave.data.lerobot import read_lerobot
        try:
            read_lerobot("nowhere")
        except MissingExtraError as e:
            print("extra:", e)
        assert skillweave.cli.main(["serve"]) == 2
    """)
    assert r.returncode == 0, r.stderr
    assert "composer True" in r.stdout
    assert "pip install 'skillweave[data]'" in r.stdout
    assert "skillweave serve needs" in r.stdout and "pip install 'skillweave[app]'" in r.stdout


def test_require_names_the_extra():
    assert require("json", "data", "x").dumps([1]) == "[1]"
    with pytest.raises(MissingExtraError, match=r"pip install 'skillweave\[ray\]'"):
        require("skillweave_no_such_module", "ray", "Sweeps on the Ray backend")


def test_extras_hold_what_the_core_does_not_need():
    meta = tomllib.loads(PYPROJECT.read_text())["project"]
    core = " ".join(meta["dependencies"])
    for name in ("ray", "gpytorch", "miniball", "qpsolvers", "pyarrow", "h5py", "fastapi"):
        assert name not in core, name
    extras = meta["optional-dependencies"]
    assert {"ray", "gpytorch", "data", "app", "dev"} <= set(extras)
    assert {"miniball", "qpsolvers"} <= {d.split(">")[0].split("[")[0] for d in extras["dev"]}
    assert "pytransform3d" in core
    # gymnasium >= 1.0 reads no "gymnasium.envs" entry points: the ids come from skillweave-gymnasium.pth
    assert "gymnasium.envs" not in meta.get("entry-points", {})
    assert tomllib.loads(PYPROJECT.read_text())["tool"]["setuptools"]["py-modules"] == ["_skillweave_gymnasium_hook"]
