"""A store's contents at a glance: one row per episode and the totals (`dataset info`)."""

from __future__ import annotations

import dataclasses as dc
from collections import Counter
from pathlib import Path

import zarr

from acp_drake.dataset import layout, store


@dc.dataclass
class EpisodeRow:
    """One episode's line of `dataset info`."""

    name: str
    scenario: str
    seed: int
    success: bool
    failure: str | None
    duration_s: float
    pose_samples: int  # per arm
    wrench_samples: int  # per arm
    frames: int  # per camera
    labelled: str  # "", "3-D" or "6-D"
    bytes: int
    wipes: int | None = None  # the wiping strokes the teacher made (wiping stores)
    # the share of the mark the teacher's first stroke covered (below 1: a recovery episode)
    first_stroke_reach: float | None = None
    # the flipping teacher's first push as a share of its drawn push (below 1: a retry episode)
    first_push_scale: float | None = None


def episode_rows(path: Path, deep: bool = False) -> list[EpisodeRow]:
    """The validated episodes of the store (`deep`: every chunk read back)."""
    rows = []
    for name in store.list_episodes(path):
        attrs = store.check_episode(path, name, deep=deep)
        group = zarr.open_group(path / name, mode="r")
        robot = layout.robot_group(0)
        frames = (group[f"{layout.camera_group(0)}/{layout.CAMERA_TIME}"].shape[0]
                  if attrs["camera_fps"] else 0)
        labels = attrs.get(layout.LABELS_ATTR)
        teacher = attrs.get("objects", {}).get("teacher", {})
        rows.append(EpisodeRow(
            name=name, scenario=str(attrs["scenario"]), seed=int(attrs["seed"]),
            success=bool(attrs["success"]), failure=attrs["metrics"].get("failure"),
            duration_s=float(attrs["duration_s"]),
            pose_samples=group[f"{robot}/{layout.ROBOT_TIME}"].shape[0],
            wrench_samples=group[f"{robot}/{layout.WRENCH_TIME}"].shape[0], frames=frames,
            labelled="" if labels is None else ("6-D" if labels.get("six_d") else "3-D"),
            bytes=store.disk_bytes(path / name), wipes=attrs["metrics"].get("wipes"),
            first_stroke_reach=teacher.get("first_stroke_reach"),
            first_push_scale=teacher.get("first_push_scale")))
    return rows


def _size(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000.0
    return f"{n:.1f} GB"


def format_info(path: Path, deep: bool = False) -> str:
    """The text `python -m acp_drake.dataset info` prints."""
    path = Path(path)
    root = store.open_store(path)
    rows = episode_rows(path, deep=deep)
    lines = [f"{path}: {root['format']} v{root['version']}, task {root['task']}"]
    if rows:
        first = store.check_episode(path, rows[0].name)
        width, height = first["camera_size"]
        lines.append(f"rates: robot {first['robot_rate_hz']:g} Hz, wrench "
                     f"{first['wrench_rate_hz']:g} Hz, camera {first['camera_fps']:g} Hz "
                     f"({width}x{height}), {first['n_arms']} arm(s)")
    header = (f"{'episode':13s} {'scenario':22s} {'seed':>5s} {'success':>7s} {'failure':14s} "
              f"{'duration':>9s} {'poses':>7s} {'wrenches':>8s} {'frames':>6s} "
              f"{'labels':>6s} {'size':>9s}")
    lines += [header, "-" * len(header)]
    for r in rows:
        success = "yes" if r.success else "no"
        lines.append(f"{r.name:13s} {r.scenario:22s} {r.seed:5d} {success:>7s} "
                     f"{r.failure or '-':14s} {r.duration_s:8.2f}s {r.pose_samples:7d} "
                     f"{r.wrench_samples:8d} {r.frames:6d} {r.labelled or '-':>6s} "
                     f"{_size(r.bytes):>9s}")
    total_s = sum(r.duration_s for r in rows)
    labelled = sum(bool(r.labelled) for r in rows)
    lines.append(f"total: {len(rows)} episodes ({sum(r.success for r in rows)} successful, "
                 f"{labelled} labelled), {total_s:.1f} s ({total_s / 60:.1f} min) of "
                 f"demonstrations; per arm {sum(r.pose_samples for r in rows)} robot and "
                 f"{sum(r.wrench_samples for r in rows)} wrench samples, "
                 f"{sum(r.frames for r in rows)} frames; {_size(store.disk_bytes(path))} on disk")
    wipes = Counter(r.wipes for r in rows if r.wipes is not None)
    if wipes:  # how often the demonstrations stroke again over what one wipe left
        lines.append("episodes by their wipes: " + ", ".join(
            f"{count} with {n}" for n, count in sorted(wipes.items())))
    short = Counter(r.wipes for r in rows if r.wipes is not None
                    and r.first_stroke_reach is not None and r.first_stroke_reach < 1.0)
    if short:  # the recovery episodes (wipe.short_first_stroke_share) among them
        lines.append("of them with the first stroke cut short: " + ", ".join(
            f"{count} with {n}" for n, count in sorted(short.items())))
    weak = sum(r.first_push_scale is not None and r.first_push_scale < 1.0 for r in rows)
    if weak:  # the retry episodes (flip.weak_first_push_share) among them
        lines.append(f"episodes whose first push was too weak to tip the item: {weak}")
    return "\n".join(lines)
