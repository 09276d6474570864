"""robomimic HDF5 datasets read and write with h5py.

Layout as robomimic's dataset docs give it (robomimic.github.io ``docs/datasets/overview.html``, "Dataset
Structure"; ``robomimic/utils/dataset.py`` reads it)::

    data                        group; attrs total (frames in all demos), env_args (JSON: env_name,
                                type, env_kwargs; robomimic's env_meta, ``type`` an EnvType)
    data/demo_N                 one group per demonstration; attr num_samples
    data/demo_N/obs/<key>       (N, ...) per observation key, e.g. robot0_eef_pos, agentview_image
    data/demo_N/next_obs/<key>  the observation after each step
    data/demo_N/actions         (N, A)
    data/demo_N/rewards         (N,)
    data/demo_N/dones           (N,)
    data/demo_N/states          (N, D) flattened simulator states (optional)
    mask/<filter_key>           names of the demos in a split (bytes), e.g. mask/train, mask/valid

Mapping to episode features: ``obs/<cam>_image`` (uint8, 4-D) <-> ``observation.images.<cam>``, any other
``obs/<key>`` <-> ``observation.<key>``, ``actions`` <-> ``action``, ``rewards`` <-> ``next.reward``,
``dones`` <-> ``next.done``, ``states`` <-> ``states``. Other per-frame features (``intervention``,
``skill`` codes) are extra datasets in the demo group, which robomimic ignores; other groups in a demo
(e.g. MimicGen's ``datagen_info``) are read as features named by their path (``datagen_info/eef_pose``).
The episode's metadata is the demo attr ``skillweave_metadata`` (JSON); rewards and dones that skillweave
had to synthesise (robomimic's loader requires them) are listed in ``skillweave_synthesized`` and dropped
when read back.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from skillweave.core.episode import ACTION, IMAGE_PREFIX, Episode
from skillweave.core.files import write_atomic
from skillweave.core.optional import require
from skillweave.core.validation import InvalidInputError
from skillweave.data.schema import check_consistent, make_episode, progress

OBS_PREFIX = "observation."
IMAGE_SUFFIX = "_image"
REWARD, DONE = "next.reward", "next.done"
# robomimic dataset key <-> episode feature, besides observations.
DEMO_KEYS = {"actions": ACTION, "rewards": REWARD, "dones": DONE, "states": "states"}
META_ATTR = "skillweave_metadata"
SYNTH_ATTR = "skillweave_synthesized"
# robomimic's EnvType.GYM_TYPE: skillweave's environments are Gymnasium environments.
GYM_ENV_TYPE = 2


def _h5py() -> Any:
    return require("h5py", "data", "robomimic datasets")


def _obs_key(feature: str) -> str:
    if feature.startswith(IMAGE_PREFIX):
        return feature[len(IMAGE_PREFIX) :] + IMAGE_SUFFIX
    return feature[len(OBS_PREFIX) :]


def _feature_key(obs_key: str, arr: Any) -> str:
    if obs_key.endswith(IMAGE_SUFFIX) and len(arr.shape) == 4 and arr.dtype == np.uint8:
        return IMAGE_PREFIX + obs_key[: -len(IMAGE_SUFFIX)]
    return OBS_PREFIX + obs_key


def write_robomimic(
    episodes: Sequence[Episode],
    path: str | Path,
    env_args: Mapping[str, Any] | None = None,
    filter_keys: Mapping[str, Sequence[int]] | None = None,
    progress_bar: bool = False,
) -> Path:
    """Write episodes as one robomimic HDF5 file.

    Args:
        episodes: one schema throughout; needs ``action``; ``observation.*`` become ``obs/*``.
        path: the ``.hdf5`` file to create (an existing file is an error).
        env_args: the ``env_args`` attribute (default: a Gymnasium env named by the first episode's
            ``metadata['env_id']`` or ``'skillweave'``).
        filter_keys: split name -> episode indices, written as ``mask/<name>``.
    """
    h5py = _h5py()
    path = Path(path)
    if path.exists():
        raise InvalidInputError(f"{path} exists; robomimic export writes a new file")
    ref = check_consistent(episodes, "robomimic")
    if ACTION not in ref:
        raise InvalidInputError(f"robomimic needs actions: the episodes lack the feature {ACTION!r}")
    targets: dict[str, str] = {}
    for k in ref:
        target = (
            "obs/" + _obs_key(k) if k.startswith(OBS_PREFIX) else next((d for d, f in DEMO_KEYS.items() if f == k), k)
        )
        top = target.split("/")[0]
        if (
            (top in ("obs", "next_obs") and not k.startswith(OBS_PREFIX))
            or target in ("obs", "next_obs")
            or target in targets.values()
            or (target in DEMO_KEYS and DEMO_KEYS[target] != k)
        ):
            raise InvalidInputError(f"feature {k!r} would be written to {target!r}, which is taken; rename it")
        if k.startswith(IMAGE_PREFIX) and ref[k][0] != np.uint8:
            raise InvalidInputError(f"image feature {k!r} must be uint8 for robomimic, got {ref[k][0]}")
        targets[k] = target
    if env_args is None:
        env_args = {
            "env_name": str(episodes[0].metadata.get("env_id", "skillweave")),
            "type": GYM_ENV_TYPE,
            "env_kwargs": {},
        }
    path.parent.mkdir(parents=True, exist_ok=True)
    for name, idx in (filter_keys or {}).items():
        bad = [j for j in idx if not 0 <= j < len(episodes)]
        if bad:
            raise InvalidInputError(f"filter key {name!r} names episodes {bad}, there are {len(episodes)}")

    def write(tmp: Path) -> None:
        with h5py.File(tmp, "w") as f:
            data = f.create_group("data")
            for i, ep in enumerate(progress(episodes, len(episodes), "robomimic export", progress_bar)):
                g = data.create_group(f"demo_{i}")
                T = len(ep)
                g.attrs["num_samples"] = T
                g.attrs[META_ATTR] = json.dumps(ep.metadata)
                synthesized = []
                for k, target in targets.items():
                    g.create_dataset(target, data=ep.features[k])
                    if target.startswith("obs/"):
                        nxt = np.concatenate([ep.features[k][1:], ep.features[k][-1:]])
                        g.create_dataset("next_" + target, data=nxt)
                # robomimic's SequenceDataset loads rewards and dones for every demo.
                if "rewards" not in g:
                    g.create_dataset("rewards", data=np.zeros(T, np.float64))
                    synthesized.append("rewards")
                if "dones" not in g:
                    g.create_dataset("dones", data=(np.arange(T) == T - 1).astype(np.int64))
                    synthesized.append("dones")
                g.attrs[SYNTH_ATTR] = json.dumps(synthesized)
            data.attrs["total"] = sum(len(ep) for ep in episodes)
            data.attrs["env_args"] = json.dumps(dict(env_args))
            for name, idx in (filter_keys or {}).items():
                f.create_dataset(f"mask/{name}", data=np.array([f"demo_{j}" for j in idx], dtype="S"))

    # a failed export leaves no partial file
    return write_atomic(path, write)


def _demo_order(name: str, where: str) -> int:
    try:
        return int(name.split("_", 1)[1])
    except (IndexError, ValueError):
        raise InvalidInputError(f"{where}: group {name!r} is not named demo_<N>") from None


def read_env_args(path: str | Path) -> dict[str, Any]:
    """The ``data`` group's ``env_args`` (JSON), or ``{}`` if the file has none."""
    h5py = _h5py()
    with h5py.File(path, "r") as f:
        raw = f["data"].attrs.get("env_args") if "data" in f else None
    if raw is None:
        return {}
    try:
        return json.loads(raw)
    except json.JSONDecodeError as e:
        raise InvalidInputError(f"{path}: data.attrs['env_args'] is not valid JSON: {e}") from e


def read_robomimic(path: str | Path, filter_key: str | None = None, progress_bar: bool = False) -> list[Episode]:
    """Load the demos of a robomimic HDF5 file (all, or those of ``mask/<filter_key>``), in demo order.

    Errors name the file, the demo and the field: no ``data`` group, a demo without ``actions``,
    lengths that disagree with ``num_samples`` or ``data.attrs['total']``, NaNs.
    """
    h5py = _h5py()
    path = Path(path)
    if not path.is_file():
        raise InvalidInputError(f"robomimic file {path} does not exist")
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise InvalidInputError(f"{path} is not a readable HDF5 file: {e}") from e
    with f:
        if "data" not in f:
            raise InvalidInputError(f"{path} has no 'data' group; robomimic files keep demos under data/demo_N")
        data = f["data"]
        if filter_key is None:
            names = sorted(data.keys(), key=lambda n: _demo_order(n, str(path)))
        else:
            if f"mask/{filter_key}" not in f:
                have = sorted(f["mask"].keys()) if "mask" in f else []
                raise InvalidInputError(f"{path} has no filter key mask/{filter_key}; it has {have}")
            names = sorted((n.decode() for n in f[f"mask/{filter_key}"][()]), key=lambda n: _demo_order(n, str(path)))
        episodes = []
        for name in progress(names, len(names), "robomimic import", progress_bar):
            where = f"{path} demo {name}"
            if name not in data:
                raise InvalidInputError(f"{where}: listed in mask/{filter_key} but missing from data")
            episodes.append(_read_demo(data[name], where))
        total, held = data.attrs.get("total"), sum(len(e) for e in episodes)
        if filter_key is None and total is not None and int(total) != held:
            raise InvalidInputError(f"{path}: data.attrs['total'] is {int(total)} but the demos hold {held} samples")
    return episodes


def _read_demo(g: Any, where: str) -> Episode:
    if "actions" not in g:
        raise InvalidInputError(f"{where}: field 'actions' is missing")
    features: dict[str, np.ndarray] = {}
    synthesized = set(json.loads(g.attrs.get(SYNTH_ATTR, "[]")))
    # Other groups (MimicGen's datagen_info, ...) are kept as features named by their HDF5 path.
    stack = [(key, item) for key, item in g.items() if key not in ("obs", "next_obs")]
    while stack:
        key, item = stack.pop()
        if hasattr(item, "keys"):
            stack.extend((f"{key}/{k}", v) for k, v in item.items())
        elif key not in synthesized:
            features[DEMO_KEYS.get(key, key)] = item[()]
    if "obs" in g:
        for key, ds in g["obs"].items():
            features[_feature_key(key, ds)] = ds[()]
    n = g.attrs.get("num_samples")
    for k, v in features.items():
        if v.ndim == 0:
            raise InvalidInputError(f"{where}: field {k!r} is a scalar, expected one row per sample")
        if n is not None and len(v) != int(n):
            raise InvalidInputError(f"{where}: field {k!r} has {len(v)} rows, num_samples is {int(n)}")
    raw = g.attrs.get(META_ATTR)
    try:
        meta = json.loads(raw) if raw is not None else {"demo": g.name.rsplit("/", 1)[-1]}
    except json.JSONDecodeError as e:
        raise InvalidInputError(f"{where}: attr {META_ATTR!r} is not valid JSON: {e}") from e
    return make_episode(features, meta, where)
