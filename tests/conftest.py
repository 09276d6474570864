import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_NUM_THREADS", "1")

from hypothesis import settings

# make test draws the same examples on every run and machine (a red CI run can be rerun and debugged);
# HYPOTHESIS_PROFILE=explore draws fresh ones for a longer search.
settings.register_profile("default", derandomize=True)
settings.register_profile("explore", derandomize=False, max_examples=200)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))
