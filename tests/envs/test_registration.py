"""Fresh interpreters: skillweave-gymnasium.pth registers the ``skillweave/<Name>-v0`` ids on `import gymnasium`.

Each test starts a real interpreter from a throwaway virtual environment whose site-packages holds the .pth
(site processes it at start-up, as after `pip install skillweave`) and a path line to this interpreter's
packages (gymnasium, mujoco, ...). The hook module and skillweave come from this checkout via PYTHONPATH, or
are left out to play an uninstalled skillweave.
"""

import os
import shutil
import subprocess
import sysconfig
import textwrap
import venv
from pathlib import Path

import gymnasium as gym
import pytest

import skillweave
from skillweave.envs import ENVS, register_envs

SRC = Path(skillweave.__file__).resolve().parents[1]
PTH = SRC / "skillweave-gymnasium.pth"


@pytest.fixture(scope="module")
def site_env(tmp_path_factory) -> Path:
    """A virtual environment with the project's .pth and this interpreter's packages; returns its site-packages."""
    root = tmp_path_factory.mktemp("venv")
    venv.create(root, with_pip=False, symlinks=True)
    (site,) = (root / "lib").glob("python3*/site-packages")
    (site / "outer-packages.pth").write_text(sysconfig.get_path("purelib") + "\n")
    shutil.copy(PTH, site / PTH.name)
    return site


def _python(site: Path, code: str, *, with_skillweave: bool = True, hook_module: bool = True):
    """Run ``code`` in a fresh interpreter of ``site``'s environment; skillweave on the path or not."""
    lib = site.parent / "hook-only"
    if not with_skillweave and hook_module:
        lib.mkdir(exist_ok=True)
        shutil.copy(SRC / "_skillweave_gymnasium_hook.py", lib)
    path = [str(SRC)] if with_skillweave else [str(lib)] if hook_module else []
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env |= {"PYTHONPATH": os.pathsep.join(path), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
            "OMP_NUM_THREADS": "1"}
    python = site.parents[2] / "bin" / "python"
    return subprocess.run([str(python), "-c", textwrap.dedent(code)], capture_output=True, text=True, env=env,
                          timeout=180, check=False)


def test_bare_id_makes_resets_and_steps_gear_assembly_in_a_fresh_interpreter(site_env):
    r = _python(site_env, """
        import sys
        assert "_skillweave_gymnasium_hook" in sys.modules and "skillweave" not in sys.modules
        import gymnasium as gym
        # registering imported only the id list: no task, no MuJoCo, no torch before make
        assert not any(m in sys.modules for m in ("mujoco", "torch", "skillweave.tasks")), sorted(sys.modules)
        env = gym.make("skillweave/GearAssembly-v0", image_size=32)
        obs, _ = env.reset(seed=0)
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        print(type(env.unwrapped).__name__, obs["observation.images.head"].shape, float(reward), terminated)
        env.close()
    """)
    assert r.returncode == 0, r.stderr
    assert "GearAssemblyEnv (32, 32, 3) 0.0 False" in r.stdout


def test_every_id_is_registered_on_import_gymnasium(site_env):
    r = _python(site_env, """
        import sys
        import gymnasium as gym
        print(sorted(i for i in gym.registry if i.startswith("skillweave/")))
        print([gym.spec(i).entry_point for i in sorted(gym.registry) if i.startswith("skillweave/")])
        print(any(getattr(f, "__name__", "") == "GymnasiumImportHook" for f in sys.meta_path))  # removed itself
    """)
    assert r.returncode == 0, r.stderr
    ids, entries, hook_still_armed = r.stdout.strip().splitlines()
    assert ids == str(sorted(ENVS))
    assert entries == str([ENVS[i] for i in sorted(ENVS)])
    assert hook_still_armed == "False"


def test_importing_skillweave_envs_first_registers_once_without_warnings(site_env):
    # skillweave.envs imports gymnasium, which fires the hook while skillweave.envs is half imported
    r = _python(site_env, """
        import warnings
        warnings.simplefilter("error")
        import skillweave.envs
        import gymnasium as gym
        print(sum(i.startswith("skillweave/") for i in gym.registry))
    """)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == str(len(ENVS))


@pytest.mark.parametrize("hook_module", [True, False], ids=["hook-without-skillweave", "pth-alone"])
def test_a_left_behind_pth_is_silent_when_skillweave_is_gone(site_env, hook_module):
    r = _python(site_env, """
        import gymnasium as gym
        print(sum(i.startswith("skillweave/") for i in gym.registry), len(gym.registry) > 0)
        print(gym.make("CartPole-v1").reset(seed=0)[0].shape)
    """, with_skillweave=False, hook_module=hook_module)
    assert r.returncode == 0, r.stderr
    assert r.stderr == ""
    assert r.stdout.split() == ["0", "True", "(4,)"]


def test_module_prefixed_id_still_works(site_env):
    # the form gymnasium itself supports: it imports the module named before ':'
    r = _python(site_env, """
        import gymnasium as gym
        env = gym.make("skillweave.envs:skillweave/RandomWalk-v0")
        print(type(env.unwrapped).__name__)
    """)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "RandomWalkEnv"


def test_register_envs_is_idempotent():
    register_envs()
    register_envs()
    assert gym.spec("skillweave/GearAssembly-v0").entry_point == "skillweave.tasks.gear.env:GearAssemblyEnv"
    assert all(gym.spec(i).entry_point == e for i, e in ENVS.items())
