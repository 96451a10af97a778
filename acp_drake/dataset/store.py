"""The zarr v3 store of demonstrations: create and open it, validate it, write an episode
atomically, read episodes back, replace their labels.

An episode is written as a standalone group under a temporary name inside the store
(`.tmp_...`, which readers skip) and then renamed to `episode_NNNN`: a crash leaves either no
episode or a whole one. Metadata updates rewrite a group's `zarr.json` through a temporary file
and a rename. Problems with a store raise UserError naming the store and the episode.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shutil
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any, NoReturn

import numpy as np
import zarr
from zarr.codecs import ZstdCodec

from acp_drake.cli import write_atomically
from acp_drake.dataset import layout
from acp_drake.dataset.streams import ArmStreams, CameraStreams, Episode, jsonable
from acp_drake.errors import UserError

# Zstandard, zarr v3's own codec: frames (chunked one per frame) shrink about 13-fold; the
# noisy float64 streams barely compress with any lossless codec (Blosc's shuffle gains about 5 %
# on them, but its process-wide lock is a semaphore that terminated workers leak).
COMPRESSORS = (ZstdCodec(level=3),)
# Every chunk is written, even an all-fill one, so that a missing chunk file means damage.
_WRITE_CONFIG = {"write_empty_chunks": True}
# Chunk files side by side in the array's folder (c.0.0, ...), not one folder per index.
_CHUNK_KEYS = {"name": "default", "configuration": {"separator": "."}}

Fail = Callable[[str], NoReturn]  # raises the EpisodeError of a problem


def _first_line(error: BaseException) -> str:
    text = str(error).strip()
    return f"{type(error).__name__}: {text.splitlines()[0]}" if text else type(error).__name__


class EpisodeError(UserError):
    """A corrupt or incomplete episode; the message names the store and the episode."""

    def __init__(self, store: Path, name: str, problem: str) -> None:
        super().__init__(f"{store}: {name}: {problem}")
        self.store, self.episode, self.problem = store, name, problem


# --- the store ---------------------------------------------------------------------------


def _read_group_json(path: Path) -> dict[str, Any]:
    """A group's zarr.json, parsed (KeyError, ValueError or OSError when damaged)."""
    meta = json.loads((path / "zarr.json").read_text())
    if meta.get("zarr_format") != 3 or meta.get("node_type") != "group":
        raise ValueError("not a zarr v3 group")
    return meta


def open_store(path: Path) -> dict[str, Any]:
    """Check that `path` is a dataset of this format; return its root attributes."""
    path = Path(path)
    if not path.is_dir():
        raise UserError(f"no dataset at {path}")
    try:
        attrs = _read_group_json(path).get("attributes", {})
    except (OSError, ValueError) as e:
        raise UserError(f"{path} is not a readable zarr v3 group ({_first_line(e)})") from None
    if attrs.get("format") != layout.FORMAT:
        raise UserError(f"{path} is not an acp_drake dataset (root attribute format is "
                        f"{attrs.get('format')!r})")
    if not isinstance(attrs.get("version"), int) or attrs["version"] > layout.VERSION:
        raise UserError(f"{path}: dataset version {attrs.get('version')!r} is newer than this "
                        f"code's {layout.VERSION}")
    return attrs


def create_store(path: Path, task: str) -> dict[str, Any]:
    """Open the dataset at `path` for adding `task` episodes, creating it if needed."""
    path = Path(path)
    if path.exists():
        attrs = open_store(path)
        if attrs.get("task") != task:
            raise UserError(f"{path} holds {attrs.get('task')!r} episodes, not {task!r}")
        return attrs
    if not path.parent.is_dir():
        raise UserError(f"folder does not exist for {path}")
    tmp = path.parent / f"{layout.TEMP_PREFIX}{path.name}.{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    root = zarr.open_group(tmp, mode="w-", zarr_format=3)
    root.attrs.update({"format": layout.FORMAT, "version": layout.VERSION, "task": task})
    os.rename(tmp, path)
    return open_store(path)


def update_attrs(group_path: Path, set_: dict[str, Any] | None = None,
                 remove: Iterable[str] = ()) -> dict[str, Any]:
    """Set and remove attributes of the group at `group_path` by rewriting its zarr.json
    atomically; return the new attributes."""
    meta = _read_group_json(group_path)
    attrs = meta.setdefault("attributes", {})
    for key in remove:
        attrs.pop(key, None)
    attrs.update(jsonable(set_ or {}))
    write_atomically(group_path / "zarr.json", json.dumps(meta, indent=2, allow_nan=False))
    return attrs


@contextlib.contextmanager
def store_lock(path: Path) -> Iterator[None]:
    """Exclusive writer's lock on the store (an flock on its directory, released on exit or
    when the process dies): one collect or label at a time."""
    fd = os.open(path, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise UserError(f"{path} is being written by another process (collect or "
                            "label); wait for it to finish") from None
        yield
    finally:
        os.close(fd)


def remove_temporaries(path: Path, keep: Iterable[str] = ()) -> int:
    """Delete what interrupted writers left behind (`.tmp_*`) but the names in `keep`; hold
    the lock. Returns the count."""
    keep = set(keep)
    count = 0
    for entry in Path(path).iterdir():
        if entry.name in keep:
            continue
        if entry.name.startswith(layout.TEMP_PREFIX) or (entry.name.startswith(".zarr.json.")
                                                         and entry.name.endswith(".tmp")):
            shutil.rmtree(entry) if entry.is_dir() else entry.unlink()
            count += 1
    return count


def list_episodes(path: Path) -> list[str]:
    """The store's episode names in order; raises if the numbering has a gap."""
    names = sorted(e.name for e in Path(path).iterdir() if layout.EPISODE_RE.match(e.name))
    for index, name in enumerate(names):
        if name != layout.episode_name(index):
            raise EpisodeError(Path(path), layout.episode_name(index),
                               f"missing (the store has {name} after it): the store is "
                               "incomplete")
    return names


def commit_episode(path: Path, temp_name: str, index: int) -> str:
    """Rename the finished temporary group `temp_name` to episode `index`; returns its name."""
    name = layout.episode_name(index)
    target = Path(path) / name
    if target.exists():
        raise EpisodeError(Path(path), name, "already exists")
    os.rename(Path(path) / temp_name, target)
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)  # the rename itself reaches the disk
    finally:
        os.close(fd)
    return name


# --- writing -------------------------------------------------------------------------------


def _write_array(group: zarr.Group, name: str, data: np.ndarray, *, image: bool = False,
                 overwrite: bool = False) -> None:
    data = np.ascontiguousarray(data)
    if image:
        chunks = (1, *data.shape[1:])
    else:
        chunks = (max(1, min(layout.ROW_CHUNK, data.shape[0])), *data.shape[1:])
    fill = np.nan if data.dtype.kind == "f" else 0
    group.create_array(name, data=data, chunks=chunks, fill_value=fill,
                       compressors=COMPRESSORS,
                       chunk_key_encoding=_CHUNK_KEYS, config=_WRITE_CONFIG,
                       overwrite=overwrite)


def write_episode(path: Path, episode: Episode) -> None:
    """Write `episode` as a new standalone group at `path` (a temporary name in the store)."""
    group = zarr.open_group(path, mode="w-", zarr_format=3)
    for i, arm in enumerate(episode.arms):
        robot = group.create_group(layout.robot_group(i))
        for name in (*layout.ROBOT_ARRAYS, *layout.WRENCH_ARRAYS):
            _write_array(robot, name, np.asarray(getattr(arm, name), dtype=np.float64))
        for name in layout.LABEL_ARRAYS:
            if getattr(arm, name) is not None:
                _write_array(robot, name, np.asarray(getattr(arm, name), dtype=np.float64))
    for i, camera in enumerate(episode.cameras):
        cam = group.create_group(layout.camera_group(i))
        _write_array(cam, layout.RGB, np.asarray(camera.rgb, dtype=np.uint8), image=True)
        _write_array(cam, layout.CAMERA_TIME, np.asarray(camera.time, dtype=np.float64))
    group.attrs.update(jsonable(episode.attrs))


def write_labels(path: Path, name: str, labels: list[dict[str, np.ndarray]],
                 label_attrs: dict[str, Any]) -> None:
    """Replace episode `name`'s labels: per arm {stiffness, virtual_target}, then the `labels`
    attribute. The attribute goes first and comes back last, so an interrupted labelling
    leaves the episode unlabelled (never labels that disagree with their attribute)."""
    group_path = Path(path) / name
    update_attrs(group_path, remove=[layout.LABELS_ATTR])
    group = zarr.open_group(group_path, mode="r+")
    for i, arm_labels in enumerate(labels):
        robot = group[layout.robot_group(i)]
        for key in layout.LABEL_ARRAYS:
            data = np.asarray(arm_labels[key], dtype=np.float64)
            try:  # a relabelling rewrites the chunks of the arrays it finds
                existing = robot[key]
                same = isinstance(existing, zarr.Array) and existing.shape == data.shape
            except Exception:  # absent, or damaged by an earlier interruption
                same = False
            if same and existing.dtype == data.dtype:
                existing[...] = data
            else:
                _write_array(robot, key, data, overwrite=True)
    update_attrs(group_path, set_={layout.LABELS_ATTR: label_attrs})


# --- validation and reading ----------------------------------------------------------------


def _get_array(group: zarr.Group, key: str, fail: Fail) -> zarr.Array:
    try:
        node = group[key]
    except KeyError:
        fail(f"{key} is missing")
    except Exception as e:  # damaged metadata: zarr raises JSON, value and type errors
        fail(f"{key} is unreadable ({_first_line(e)})")
    if not isinstance(node, zarr.Array):
        fail(f"{key} is not an array")
    return node


def _chunks_on_disk(folder: Path) -> int:
    """Chunk files of the array stored in `folder` (chunk keys c.i.j...)."""
    try:
        return sum(1 for entry in os.scandir(folder) if entry.name.startswith("c."))
    except OSError:
        return 0


def _check_array(array: zarr.Array, key: str, dtype: str, shape: tuple, folder: Path,
                 fail: Fail) -> None:
    """dtype, shape (None entries: any size) and that every chunk was written."""
    if str(array.dtype) != dtype:
        fail(f"{key} has dtype {array.dtype}, expected {dtype}")
    if len(array.shape) != len(shape) or any(s is not None and a != s
                                              for a, s in zip(array.shape, shape, strict=True)):
        expected = tuple("*" if s is None else s for s in shape)
        fail(f"{key} has shape {array.shape}, expected {expected}")
    on_disk = _chunks_on_disk(folder / key)
    if on_disk != array.nchunks:
        fail(f"{key} is incomplete ({on_disk} of {array.nchunks} chunks on disk)")


def _check_times(times: np.ndarray, key: str, fail: Fail) -> None:
    if not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0.0):
        fail(f"{key} is not finite and strictly increasing")


def check_episode(path: Path, name: str, deep: bool = False) -> dict[str, Any]:
    """Validate episode `name` (attributes, arrays, shapes, chunks on disk; with `deep`, read
    every chunk and check the timestamps); return its attributes. Raises EpisodeError."""
    return _validate(Path(path), name, deep)[0]


def _validate(path: Path, name: str, deep: bool) -> tuple[dict[str, Any], dict[str, zarr.Array]]:
    """check_episode, also returning the episode's opened arrays by key."""

    def fail(problem: str) -> NoReturn:
        raise EpisodeError(path, name, problem)

    try:
        group = zarr.open_group(path / name, mode="r")
        attrs = dict(group.attrs)
    except Exception as e:  # missing or damaged zarr.json
        fail(f"unreadable group ({_first_line(e)})")
    missing = [key for key in layout.EPISODE_ATTRS if key not in attrs]
    if missing:
        fail(f"incomplete: attributes {', '.join(missing)} missing")
    n_arms = attrs["n_arms"]
    if not isinstance(n_arms, int) or n_arms < 1:
        fail(f"n_arms is {n_arms!r}")
    labelled = layout.LABELS_ATTR in attrs
    arrays: list[tuple[str, zarr.Array]] = []
    for i in range(n_arms):
        robot = layout.robot_group(i)
        sizes = {}
        groups = ((layout.ROBOT_ARRAYS, layout.ROBOT_TIME),
                  (layout.WRENCH_ARRAYS, layout.WRENCH_TIME),
                  (layout.LABEL_ARRAYS if labelled else {}, layout.ROBOT_TIME))
        for names, size_key in groups:
            for key, trailing in names.items():
                full = f"{robot}/{key}"
                array = _get_array(group, full, fail)
                n = sizes.setdefault(size_key, array.shape[0] if array.ndim else -1)
                _check_array(array, full, "float64", (n, *trailing), path / name, fail)
                arrays.append((full, array))
        if sizes[layout.ROBOT_TIME] < 2 or sizes[layout.WRENCH_TIME] < 2:
            fail(f"{robot} has fewer than two samples")
    width, height = attrs["camera_size"]
    for i in range(n_arms if attrs["camera_fps"] else 0):
        camera = layout.camera_group(i)
        rgb = _get_array(group, f"{camera}/{layout.RGB}", fail)
        _check_array(rgb, f"{camera}/{layout.RGB}", "uint8", (None, height, width, 3),
                     path / name, fail)
        times = _get_array(group, f"{camera}/{layout.CAMERA_TIME}", fail)
        _check_array(times, f"{camera}/{layout.CAMERA_TIME}", "float64", (rgb.shape[0],),
                     path / name, fail)
        arrays += [(f"{camera}/{layout.RGB}", rgb), (f"{camera}/{layout.CAMERA_TIME}", times)]
    if deep:
        for key, array in arrays:
            try:
                data = array[...]
            except Exception as e:  # a damaged chunk fails to decompress
                fail(f"{key} is unreadable ({_first_line(e)})")
            if key.endswith("time"):
                _check_times(data, key, fail)
            elif data.dtype.kind == "f" and not np.all(np.isfinite(data)):
                fail(f"{key} contains NaN or inf (lost chunks read as NaN)")
    return attrs, dict(arrays)


def read_arms(path: Path, name: str,
              keys: tuple[str, ...]) -> tuple[dict[str, Any], list[dict[str, np.ndarray]]]:
    """Episode `name`'s attributes and, per arm, the arrays `keys` (validated first)."""
    path = Path(path)
    attrs, arrays = _validate(path, name, deep=False)
    return attrs, [{key: _read(arrays, f"{layout.robot_group(i)}/{key}", path, name)
                    for key in keys} for i in range(attrs["n_arms"])]


def _read(arrays: dict[str, zarr.Array], key: str, path: Path, name: str) -> np.ndarray:
    try:
        return arrays[key][...]
    except Exception as e:  # a damaged chunk fails to decompress
        raise EpisodeError(path, name, f"{key} is unreadable ({_first_line(e)})") from None


def read_episode(path: Path, name: str, images: bool = True) -> Episode:
    """Episode `name` in memory (validated first); without `images`, cameras hold times and
    an empty (0, H, W, 3) frame array."""
    path = Path(path)
    attrs, arrays = _validate(path, name, deep=False)
    keys = (*layout.ROBOT_ARRAYS, *layout.WRENCH_ARRAYS,
            *(layout.LABEL_ARRAYS if layout.LABELS_ATTR in attrs else ()))
    arms = [ArmStreams(**{key: _read(arrays, f"{layout.robot_group(i)}/{key}", path, name)
                          for key in keys}) for i in range(attrs["n_arms"])]
    cameras = []
    width, height = attrs["camera_size"]
    for i in range(attrs["n_arms"] if attrs["camera_fps"] else 0):
        camera = layout.camera_group(i)
        rgb = (_read(arrays, f"{camera}/{layout.RGB}", path, name) if images
               else np.zeros((0, height, width, 3), dtype=np.uint8))
        times = _read(arrays, f"{camera}/{layout.CAMERA_TIME}", path, name)
        cameras.append(CameraStreams(time=times, rgb=rgb))
    return Episode(attrs=attrs, arms=arms, cameras=cameras)


def disk_bytes(path: Path) -> int:
    """Bytes of the files under `path`."""
    total = 0
    for folder, _, files in os.walk(path):
        total += sum(os.path.getsize(os.path.join(folder, f)) for f in files)
    return total
