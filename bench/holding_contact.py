"""How the demonstrations' holding hand meets the vase: the speed and force of its arrival.

    python bench/holding_contact.py DATA.zarr [--arm 1] [--fast 0.2]

For each episode of a wiping store, finds the holding arm's fastest move after the first
0.3 s (which hold the start's transients): the stretch around its peak speed in which the
sponge moves faster than `--fast` m/s. Prints the quartiles over episodes of when that move
began, how far it went, its peak speed, and the peak wrist force (averaged over 10 ms, as the
protective stop filters it) from its start to 0.3 s after its end. A policy imitates what it is
shown: a hand that lunges the last centimetres into the vase teaches a lunge whose depth the
policy must guess from its camera. Also prints when each arm's sponge first touched (the
sensor force above 2 N for 0.1 s) and in how many episodes the holding sponge came second.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import zarr

from acp_drake.cli import exit_on_user_error
from acp_drake.dataset import store
from acp_drake.errors import UserError

SETTLE_S = 0.3  # the move is looked for after this [s]
FILTER_S = 0.01  # the protective stop's force average [s]
# A contact: the sensor force above this [N] for CONTACT_S, after CONTACT_AFTER_S (before it,
# the start's transients read as force).
CONTACT_N, CONTACT_S, CONTACT_AFTER_S = 2.0, 0.1, 0.5


def fastest_move(time: np.ndarray, pose: np.ndarray, wrench_time: np.ndarray,
                 wrench: np.ndarray, fast: float) -> tuple[float, float, float, float]:
    """(start [s], length [m], peak speed [m/s], peak force [N]) of one arm's fastest move."""
    speed = np.linalg.norm(np.diff(pose[:, :3], axis=0), axis=1) / np.diff(time)
    speed[time[1:] <= SETTLE_S] = 0.0
    peak = int(np.argmax(speed))
    start = peak
    while start > 0 and speed[start - 1] > fast:
        start -= 1
    end = peak
    while end + 1 < len(speed) and speed[end + 1] > fast:
        end += 1
    length = float(np.linalg.norm(pose[end + 1, :3] - pose[start, :3]))
    dt = float(np.median(np.diff(wrench_time)))
    window = max(1, round(FILTER_S / dt))
    kernel = np.ones(window) / window
    smooth = np.stack([np.convolve(c, kernel, "same") for c in wrench[:, :3].T], axis=1)
    force = np.linalg.norm(smooth, axis=1)
    a, b = np.searchsorted(wrench_time, [time[start], time[end + 1] + 0.3])
    return float(time[start]), length, float(speed[peak]), float(force[a:b].max())


def first_contact(wrench_time: np.ndarray, wrench: np.ndarray) -> float:
    """When the sponge first touched [s]: the sensor force stays above CONTACT_N for CONTACT_S
    (NaN if it never does)."""
    dt = float(np.median(np.diff(wrench_time)))
    n = max(1, round(CONTACT_S / dt))
    above = np.linalg.norm(wrench[:, :3], axis=1) > CONTACT_N
    held = np.convolve(above.astype(float), np.ones(n), "valid") >= n  # [j, j + n) all above
    hits = np.nonzero(held & (wrench_time[:len(held)] > CONTACT_AFTER_S))[0]
    return float(wrench_time[hits[0]]) if len(hits) else float("nan")


def _quartiles_row(label: str, values: np.ndarray) -> str:
    q = np.nanpercentile(values, [25, 50, 75])
    return f"  {label:34s} {q[0]:7.2f} {q[1]:7.2f} {q[2]:7.2f}   (max {np.nanmax(values):.2f})"


@exit_on_user_error
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("data", help="a wiping store, PATH.zarr")
    parser.add_argument("--arm", type=int, default=1, help="the holding arm (default 1)")
    parser.add_argument("--fast", type=float, default=0.2, help="a move's speed [m/s]")
    args = parser.parse_args()
    store.open_store(Path(args.data))  # a UserError unless it is a dataset
    names = store.list_episodes(Path(args.data))
    root = zarr.open_group(args.data, mode="r")
    rows, contacts = [], []
    for name in names:
        key = f"robot{args.arm}"
        if key not in root[name]:
            raise UserError(f"{args.data}: {name} has no arm {args.arm}")
        arm = root[name][key]
        wrench_time = np.asarray(arm["wrench_time"][...], float)
        wrench = np.asarray(arm["wrench"][...], float)
        rows.append(fastest_move(np.asarray(arm["time"][...], float),
                                 np.asarray(arm["pose"][...], float), wrench_time, wrench,
                                 args.fast))
        other = root[name].get(f"robot{1 - args.arm}") if args.arm in (0, 1) else None
        contacts.append((first_contact(wrench_time, wrench), float("nan") if other is None
                         else first_contact(np.asarray(other["wrench_time"][...], float),
                                            np.asarray(other["wrench"][...], float))))
    if not rows:
        raise UserError(f"{args.data} holds no episodes")
    table = np.array(rows)
    print(f"{args.data}: arm {args.arm}'s fastest move (above {args.fast:g} m/s, after "
          f"{SETTLE_S} s) in {len(rows)} episodes; quartiles 25/50/75 %")
    labels = ("started [s]", "length [cm]", "peak speed [m/s]",
              "peak force until 0.3 s after [N]")
    scale = (1.0, 100.0, 1.0, 1.0)
    for column, (label, factor) in enumerate(zip(labels, scale, strict=True)):
        print(_quartiles_row(label, table[:, column] * factor))
    touch = np.array(contacts)
    print(_quartiles_row(f"arm {args.arm}'s first contact [s]", touch[:, 0]))
    if not np.isnan(touch[:, 1]).all():
        print(_quartiles_row(f"arm {1 - args.arm}'s first contact [s]", touch[:, 1]))
        both = ~np.isnan(touch).any(axis=1)
        later = int((touch[both, 0] > touch[both, 1]).sum())
        print(f"  arm {args.arm} touched second in {later} of the {int(both.sum())} episodes "
              f"where both touched")


if __name__ == "__main__":
    main()
