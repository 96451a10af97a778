"""What the wiping arm's wrist camera shows while the hand lines up with the mark: a picture.

    python bench/wipe_frames.py DATA.zarr [--episodes 3,10,42,100] [--times 0,0.3,...,2.1]
        [--out docs/wipe_approach_frames.png]

One row per demonstration, one column per time [s]: camera 0's frame at that time, titled with
how far the wiping hand still had to go down (+) or up (-) to the height of its first contact
(sensor force above 2 N for 0.3 s). It shows where the mark is in view while the policy must
decide how far to go, and where the sponge and the tool hide it. Then prints, over all the
store's demonstrations with a contact, when the hand was level with its first contact's height
(within LEVEL [m] from then on) and when it touched: how long the policy has to get there.
"""

from __future__ import annotations

import argparse
import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import zarr  # noqa: E402

from acp_drake.cli import exit_on_user_error, write_atomically  # noqa: E402
from acp_drake.dataset.layout import camera_group, episode_name, robot_group  # noqa: E402
from acp_drake.errors import UserError  # noqa: E402

CONTACT_FORCE, CONTACT_TIME = 2.0, 0.3  # a contact: above this force [N] for this long [s]
LEVEL = 0.005  # [m]


def first_contact(robot) -> int | None:
    """Index of the robot sample at one arm's first contact: the sensor force first stays
    above CONTACT_FORCE for CONTACT_TIME. None if it never does."""
    wrench, wrench_time = robot["wrench"][:], robot["wrench_time"][:]
    run = max(1, int(CONTACT_TIME / np.median(np.diff(wrench_time))))
    pressed = np.linalg.norm(wrench[:, :3], axis=1) > CONTACT_FORCE
    held = np.convolve(pressed, np.ones(run), mode="valid") >= run
    if not held.any():
        return None
    time = robot["time"][:]
    return min(int(np.searchsorted(time, wrench_time[np.argmax(held)])), len(time) - 1)


def level_and_contact_times(robot) -> tuple[float, float] | None:
    """(when the hand's height stays within LEVEL of its first contact's, when it touched) [s
    from the start] of one arm's streams; None without a contact."""
    i = first_contact(robot)
    if i is None:
        return None
    time, z = robot["time"][:], robot["pose"][:, 2]
    away = np.flatnonzero(np.abs(z[:i] - z[i]) > LEVEL)
    t_level = time[away[-1] + 1] if len(away) else time[0]
    return float(t_level - time[0]), float(time[i] - time[0])


@exit_on_user_error
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", type=Path)
    parser.add_argument("--episodes", default="3,10,42,100")
    parser.add_argument("--times", default="0,0.3,0.6,0.9,1.2,1.5,1.8,2.1")
    parser.add_argument("--out", type=Path, default=Path("docs/wipe_approach_frames.png"))
    args = parser.parse_args()
    if not args.data.is_dir():
        raise UserError(f"no dataset at {args.data}")
    store = zarr.open_group(str(args.data), mode="r")
    episodes = [int(e) for e in args.episodes.split(",")]
    times = [float(t) for t in args.times.split(",")]
    missing = [e for e in episodes if episode_name(e) not in store]
    if missing:
        raise UserError(f"{args.data} has no episode(s) {missing}")
    fig, axes = plt.subplots(len(episodes), len(times), squeeze=False,
                             figsize=(1.6 * len(times), 1.8 * len(episodes)))
    for row, index in enumerate(episodes):
        episode = store[episode_name(index)]
        robot, camera = episode[robot_group(0)], episode[camera_group(0)]
        time, pose = robot["time"][:], robot["pose"][:]
        i_contact = first_contact(robot)
        if i_contact is None:
            raise UserError(f"{episode_name(index)}: the wiping arm never touched the vase")
        t_contact, z_contact = time[i_contact], pose[i_contact, 2]
        frame_time, rgb = camera["time"][:], camera["rgb"]
        for col, t in enumerate(times):
            ax = axes[row, col]
            ax.set_axis_off()
            k = int(np.searchsorted(frame_time, frame_time[0] + t + 1e-9)) - 1
            i = min(np.searchsorted(time, time[0] + t), len(time) - 1)
            if k < 0 or k >= len(frame_time):
                continue
            ax.imshow(rgb[k])
            contact = " (contact)" if time[0] + t >= t_contact else ""
            ax.set_title(f"{t:.1f} s: {(pose[i, 2] - z_contact) * 100:+.1f} cm{contact}",
                         fontsize=7)
        axes[row, 0].text(-0.08, 0.5, f"episode {index}", rotation=90, fontsize=7,
                          transform=axes[row, 0].transAxes, ha="right", va="center")
    fig.suptitle("wrist camera 0 while the wiping hand lines up; title: height above its "
                 "first contact's", fontsize=8)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    png = io.BytesIO()
    fig.savefig(png, format="png", dpi=80)
    write_atomically(args.out, png.getvalue())
    print(f"wrote {args.out}")
    times_all = [level_and_contact_times(store[name][robot_group(0)])
                 for name in sorted(store.group_keys())]
    level, contact = np.array([t for t in times_all if t is not None]).T
    print(f"{len(level)} of {len(times_all)} demonstrations touched: the hand was level with its "
          f"first contact (within {LEVEL * 100:.1f} cm) from {np.median(level):.2f} s (median; "
          f"quartiles {np.percentile(level, 25):.2f}-{np.percentile(level, 75):.2f} s) and "
          f"touched at {np.median(contact):.2f} s ({np.median(contact - level):.2f} s later)")


if __name__ == "__main__":
    main()
