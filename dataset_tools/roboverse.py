"""Convert the paper's original data files (roboverse ``.npy``) into a LeRobotDataset.

Input: ``np.save`` of a list of trajectory dicts with ``observations`` and ``next_observations``
(lists of dicts holding an HxWx3 ``image``, uint8 or float, and a ``state`` vector), ``actions``,
``rewards``, ``terminals``, ``agent_infos`` and ``env_infos`` (dicts holding ``task_idx``). Each trajectory
becomes one episode; ``--task_map`` names the task of each ``task_idx``.

Such a file is a pickle, and unpickling runs whatever functions the file names, so it is not read with
``np.load(allow_pickle=True)``: only the containers and numpy arrays the format is made of are unpickled,
and a file naming anything else is refused before any of it runs. Everything is checked before anything is
written; each problem is one line naming the trajectory and step.
"""

from __future__ import annotations

import codecs
import io
import pickle
from collections import OrderedDict
from dataclasses import dataclass
from numbers import Integral
from pathlib import Path

import numpy as np

from lerobot_ariel.dataset_schema import DONE, REWARD

from .inspect import DatasetError
from .task_rows import resolve_registry, task_row
from .writing import new_dataset

REQUIRED = ("observations", "actions", "rewards", "terminals", "env_infos")
NPY_MAGIC = b"\x93NUMPY"


def parse_task_map(text: str, registry=None) -> dict[int, dict]:
    """``"0=duck_in_bowl,1=take the duck out of the bowl"`` or ``"2=put the cup on the saucer:forward"``."""
    out: dict[int, dict] = {}
    registry = resolve_registry(registry)  # --registry: the user's tasks beside the bundled ones
    for item in filter(None, (p.strip() for p in text.split(","))):
        if "=" not in item:
            raise DatasetError(f"--task_map entry {item!r} must look like 'TASK_IDX=task'")
        idx, name = item.split("=", 1)
        try:
            key = int(idx)
        except ValueError as e:
            raise DatasetError(f"--task_map entry {item!r}: {idx!r} is not an integer task_idx") from e
        description, row = task_row(name, registry=registry)
        out[key] = {"description": description, **row}
    if not out:
        raise DatasetError("--task_map is empty")
    return out


# ---- reading without running anything ----------------------------------------------------------------
def _allowed_globals() -> dict[tuple[str, str], object]:
    """What pickled object arrays of dicts, lists and numpy arrays/scalars refer to, under the module names
    numpy 1 (``numpy.core``) and numpy 2 (``numpy._core``) write; resolved here, never imported by name."""
    try:
        from numpy._core import multiarray, numeric
    except ImportError:  # numpy 1.x
        from numpy.core import multiarray, numeric
    allowed: dict[tuple[str, str], object] = {
        ("numpy", "ndarray"): np.ndarray,
        ("numpy", "dtype"): np.dtype,
        ("builtins", "set"): set,
        ("builtins", "frozenset"): frozenset,
        ("collections", "OrderedDict"): OrderedDict,
        ("_codecs", "encode"): codecs.encode,  # how pickle protocol 2 stores bytes (an array's raw data)
    }
    for core in ("numpy.core", "numpy._core"):
        allowed[(f"{core}.multiarray", "_reconstruct")] = multiarray._reconstruct  # ndarray(type, shape, dtype)
        allowed[(f"{core}.multiarray", "scalar")] = multiarray.scalar  # a numpy scalar, e.g. an np.int64 task_idx
        allowed[(f"{core}.numeric", "_frombuffer")] = numeric._frombuffer  # an array under pickle protocol 5
    return allowed


class _Refused(pickle.UnpicklingError):
    """A pickle that names a global outside the allowed ones."""


class _SafeUnpickler(pickle.Unpickler):
    # Every global a pickle calls or builds passes through find_class; refusing it here means the
    # unpickler never holds anything callable beyond the allowed constructors.
    _allowed = _allowed_globals()

    def find_class(self, module: str, name: str):
        try:
            return self._allowed[(module, name)]
        except KeyError:
            raise _Refused(f"{module}.{name}") from None


def _unpickle(f: io.BufferedIOBase, path: Path):
    try:
        return _SafeUnpickler(f, encoding="ASCII").load()  # numpy's own settings for .npy pickles
    except _Refused as e:
        raise DatasetError(
            f"{path} would run {e} when unpickled, which a roboverse file never needs: refused, nothing in it ran"
        ) from None
    except Exception as e:  # truncated or not a pickle at all
        raise DatasetError(f"{path} is not a .npy file numpy can read: {type(e).__name__}: {e}") from None


def _read_file(path: Path):
    """The file's array (or, for a plain pickle, object), reading only data and allowed containers."""
    with open(path, "rb") as f:
        head = f.read(len(NPY_MAGIC))
        f.seek(0)
        if head.startswith(b"PK\x03\x04"):
            raise DatasetError(f"{path} is an .npz archive; convert-roboverse reads the .npy trajectory files")
        if head != NPY_MAGIC:  # np.load reads anything else as a pickle, and so does this, safely
            return _unpickle(f, path)
        try:
            version = np.lib.format.read_magic(f)
            readers = {(1, 0): np.lib.format.read_array_header_1_0, (2, 0): np.lib.format.read_array_header_2_0}
            dtype = readers[version](f)[2] if version in readers else None
        except Exception as e:
            raise DatasetError(f"{path} is not a .npy file numpy can read: {e}") from None
        if dtype is None or not dtype.hasobject:  # plain data (or a newer header): nothing to unpickle
            f.seek(0)
            try:
                return np.load(f, allow_pickle=False)
            except Exception as e:
                raise DatasetError(f"{path} is not a .npy file numpy can read: {e}") from None
        return _unpickle(f, path)  # an object array's .npy payload is the pickle of the array


def _load(path: Path) -> list[dict]:
    if not path.is_file():
        raise DatasetError(f"{path} does not exist" if not path.exists() else f"{path} is not a file")
    data = _read_file(path)
    if isinstance(data, np.ndarray) and data.ndim == 0:
        data = data.item()
    if isinstance(data, dict):  # one trajectory saved on its own
        data = [data]
    if isinstance(data, np.ndarray) and data.dtype == object and data.ndim == 1:
        data = list(data)
    if not isinstance(data, (list, tuple)):
        what = f"a {data.dtype} array of shape {data.shape}" if isinstance(data, np.ndarray) else type(data).__name__
        raise DatasetError(f"{path} holds {what}, not a list of trajectory dicts")
    if not data:
        raise DatasetError(f"{path} holds no trajectories")
    for i, t in enumerate(data):
        if not isinstance(t, dict):
            raise DatasetError(f"{path}: trajectory {i} is a {type(t).__name__}, expected a dict")
        missing = [k for k in REQUIRED if k not in t]
        if missing:
            raise DatasetError(f"{path}: trajectory {i} lacks {missing}")
    return list(data)


# ---- checking the structure ----------------------------------------------------------------------------
@dataclass
class _Trajectory:
    actions: np.ndarray  # (n, action_dim) float32
    rewards: np.ndarray  # (n,) float32
    terminals: np.ndarray  # (n,) bool
    task_idx: list[int]
    images: list[np.ndarray]  # HxWx3, as stored (uint8, other integers or float), checked to fit 0..255
    states: np.ndarray | None  # (n, state_dim) float32
    float_max: float  # the largest value of its float images (-inf when it has none)


def _sequence(t: dict, key: str, n: int | None, where: str):
    value = t[key]
    if not isinstance(value, (list, tuple, np.ndarray)) or (isinstance(value, np.ndarray) and value.ndim == 0):
        raise DatasetError(f"{where}: {key} is a {type(value).__name__}, expected a list or an array")
    if n is not None and len(value) != n:
        raise DatasetError(f"{where}: has {len(value)} {key} for {n} actions")
    return value


def _numbers(value, what: str, where: str, kinds: str = "biuf") -> np.ndarray:
    """``value`` as a finite numeric array, or one line saying why not."""
    try:
        arr = np.asarray(value)
    except Exception as e:  # ragged nested lists
        raise DatasetError(f"{where}: {what} is not a numeric array ({e})") from None
    if arr.dtype.kind not in kinds:
        raise DatasetError(f"{where}: {what} has dtype {arr.dtype}, expected numbers")
    if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        raise DatasetError(f"{where}: {what} holds NaN or inf")
    return arr


def _image(obs, where: str) -> np.ndarray:
    """The observation's camera image as HxWx3 (transposed from 3xHxW if needed), its values in 0..255."""
    if not isinstance(obs, dict):
        raise DatasetError(f"{where}: the observation is a {type(obs).__name__}, expected a dict with 'image'")
    if "image" not in obs:
        raise DatasetError(f"{where}: observation has no 'image'")
    img = _numbers(obs["image"], "image", where, kinds="uif")
    if img.ndim == 3 and img.shape[0] == 3 and img.shape[-1] != 3:
        img = img.transpose(1, 2, 0)
    if img.ndim != 3 or img.shape[-1] != 3 or img.shape[0] != img.shape[1] or not img.size:
        raise DatasetError(f"{where}: image has shape {img.shape}, expected HxWx3 (or 3xHxW) square")
    if img.dtype != np.uint8 and img.size:
        lo, hi = float(img.min()), float(img.max())
        if lo < 0 or hi > 255:  # casting would wrap these around (256 -> 0, -1 -> 255)
            raise DatasetError(
                f"{where}: image values span [{lo:.4g}, {hi:.4g}]; expected 0..255, or 0..1 for float images"
            )
    return img


def _task_idx(info, task_map: dict[int, dict], where: str) -> int:
    if not isinstance(info, dict):
        raise DatasetError(f"{where}: env_infos entry is a {type(info).__name__}, expected a dict with 'task_idx'")
    idx = info.get("task_idx")
    if isinstance(idx, np.ndarray) and idx.size == 1:
        idx = idx.reshape(-1)[0]
    if not isinstance(idx, Integral) or isinstance(idx, bool) or int(idx) not in task_map:
        shown = int(idx) if isinstance(idx, Integral) else repr(idx)
        raise DatasetError(f"{where}: has task_idx {shown}, not in --task_map {sorted(task_map)}")
    return int(idx)


def _check_trajectory(t: dict, task_map: dict[int, dict], where: str) -> _Trajectory:
    actions = _numbers(_sequence(t, "actions", None, where), "actions", where)
    n = len(actions)
    if n == 0:
        raise DatasetError(f"{where}: has no actions")
    try:
        actions = actions.reshape(n, -1).astype(np.float32)
    except ValueError:
        raise DatasetError(f"{where}: actions of shape {actions.shape} are not one vector per step") from None
    rewards = _numbers(_sequence(t, "rewards", n, where), "rewards", where).astype(np.float32).reshape(-1)
    terminals = _numbers(_sequence(t, "terminals", n, where), "terminals", where).astype(bool).reshape(-1)
    if len(rewards) != n or len(terminals) != n:
        raise DatasetError(f"{where}: rewards and terminals need one value per action ({n})")
    infos = _sequence(t, "env_infos", n, where)
    task_idx = [_task_idx(info, task_map, f"{where} step {s}") for s, info in enumerate(infos)]
    observations = _sequence(t, "observations", n, where)
    images = [_image(obs, f"{where} step {s}") for s, obs in enumerate(observations)]
    float_max = max((float(img.max()) for img in images if img.dtype.kind == "f" and img.size), default=-np.inf)
    has_state = "state" in observations[0]
    states = []
    for s, obs in enumerate(observations):
        if ("state" in obs) != has_state:
            raise DatasetError(f"{where} step {s}: has {'no ' if has_state else ''}'state', unlike step 0")
        if has_state:
            states.append(_numbers(obs["state"], "state", f"{where} step {s}").astype(np.float32).reshape(-1))
    if has_state and len({len(x) for x in states}) > 1:
        raise DatasetError(f"{where}: state vectors of different lengths {sorted({len(x) for x in states})}")
    return _Trajectory(actions, rewards, terminals, task_idx, images, np.stack(states) if has_state else None,
                       float_max)  # fmt: skip


def _check_consistent(trajs: list[_Trajectory], path: Path) -> None:
    """Every trajectory has trajectory 0's action and state dimensions and image size."""
    first = trajs[0]
    state_dim = None if first.states is None else first.states.shape[1]
    for i, tr in enumerate(trajs):
        if tr.actions.shape[1] != first.actions.shape[1]:
            raise DatasetError(f"{path}: trajectory {i} has actions of another dimension than trajectory 0 "
                               f"({first.actions.shape[1]})")  # fmt: skip
        if (None if tr.states is None else tr.states.shape[1]) != state_dim:
            raise DatasetError(f"{path}: trajectory {i} has states of another dimension than trajectory 0 "
                               f"({state_dim})")  # fmt: skip
        for s, img in enumerate(tr.images):
            if img.shape != first.images[0].shape:
                raise DatasetError(
                    f"{path}: trajectory {i} step {s}: image {img.shape} differs from {first.images[0].shape}"
                )


def _to_uint8(img: np.ndarray, float_scale: float) -> np.ndarray:
    """A checked image as uint8: integers as they are (0..255), floats scaled by ``float_scale`` and rounded."""
    if img.dtype == np.uint8:
        return img
    if img.dtype.kind in "iu":
        return img.astype(np.uint8)
    return np.rint(img.astype(np.float64) * float_scale).astype(np.uint8)


# ---- writing ---------------------------------------------------------------------------------------------
def convert_roboverse(path: Path, root: Path, task_map: dict[int, dict], repo_id: str, fps: int = 24) -> int:
    """Write the dataset at ``root`` (must not exist); returns the number of episodes."""
    if root.exists():
        raise DatasetError(f"{root} already exists; choose another --dataset.root or remove it")
    # check everything before writing anything
    trajs = [_check_trajectory(t, task_map, f"{path}: trajectory {i}") for i, t in enumerate(_load(path))]
    _check_consistent(trajs, path)
    # Float images are read as 0..1 when none in the file exceeds 1, else as 0..255 (decided for the whole
    # file, so that a dark 0..255 image is not brightened 255-fold).
    float_scale = 255.0 if max(tr.float_max for tr in trajs) <= 1.0 else 1.0
    first = trajs[0]
    feats = {
        "observation.images.top": {"dtype": "image", "shape": first.images[0].shape,
                                   "names": ["height", "width", "channels"]},  # fmt: skip
        "action": {"dtype": "float32", "shape": (first.actions.shape[1],), "names": None},
        REWARD: {"dtype": "float32", "shape": (1,), "names": None},
        DONE: {"dtype": "bool", "shape": (1,), "names": None},
    }
    if first.states is not None:
        feats["observation.state"] = {"dtype": "float32", "shape": (first.states.shape[1],), "names": None}
    table = {row["description"]: {k: v for k, v in row.items() if k != "description"} for row in task_map.values()}
    with new_dataset(root, repo_id, fps, feats, table) as ds:
        for tr in trajs:
            n = len(tr.actions)
            for s in range(n):
                frame = {
                    "observation.images.top": _to_uint8(tr.images[s], float_scale),
                    "action": tr.actions[s],
                    REWARD: tr.rewards[s : s + 1],
                    DONE: np.array([bool(tr.terminals[s]) or s == n - 1]),
                    "task": task_map[tr.task_idx[s]]["description"],
                }
                if tr.states is not None:
                    frame["observation.state"] = tr.states[s]
                ds.add_frame(frame)
            ds.save_episode()
    return len(trajs)
