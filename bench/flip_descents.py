"""How often the flipping teacher comes down on the item in its demonstrations.

    python bench/flip_descents.py STORE.zarr [--down 0.035] [--up 0.045]

A descent is the finger's measured height (the TCP's z in world) falling below `--down` after
it was above `--up` (the hysteresis keeps a push's jitter from counting twice); every episode
starts above both. One descent is a flip at the first try; more are the teacher's retries
(flip_teacher: a pivot that loses the item or makes no progress backs off and starts again).
Prints the successful episodes by their number of descents, per scenario, and the items of
those with more than one: what a policy that retries could have learned it from.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import zarr

from acp_drake.cli import UserErrorParser, exit_on_user_error
from acp_drake.dataset.store import list_episodes, open_store
from acp_drake.errors import UserError

DOWN_M, UP_M = 0.035, 0.045  # a descent: below DOWN_M after above UP_M [m]


def descents(z: np.ndarray, down: float, up: float) -> int:
    """How many times z falls below `down` after being above `up` (it starts above)."""
    count, above = 0, True
    for value in z:
        if above and value < down:
            count, above = count + 1, False
        elif not above and value > up:
            above = True
    return count


@exit_on_user_error
def main() -> None:
    parser = UserErrorParser(description=__doc__.split("\n")[0])
    parser.add_argument("store", type=Path)
    parser.add_argument("--down", type=float, default=DOWN_M, help="[m]")
    parser.add_argument("--up", type=float, default=UP_M, help="[m]")
    args = parser.parse_args()
    if not args.down < args.up:
        parser.error("--down must be below --up")
    if open_store(args.store).get("task") != "flip":
        raise UserError(f"{args.store} is not a flipping dataset")
    root = zarr.open_group(args.store, mode="r")
    by_scenario: dict[str, Counter] = {}
    retried_items: Counter = Counter()
    for name in list_episodes(args.store):
        episode = root[name]
        if not episode.attrs["success"]:
            continue
        n = descents(episode["robot0/pose"][:, 2], args.down, args.up)
        by_scenario.setdefault(episode.attrs["scenario"], Counter())[n] += 1
        if n > 1:
            retried_items[episode.attrs["metrics"]["item"]] += 1
    if not by_scenario:
        raise UserError(f"{args.store}: no successful episodes")
    total = sum(by_scenario.values(), Counter())
    print(f"{args.store}: {sum(total.values())} successful episodes by their descents "
          f"(below {args.down} m after above {args.up} m)")
    for scenario, counts in sorted(by_scenario.items()) + [("all", total)]:
        print(f"  {scenario:14s} " + ", ".join(f"{n}: {counts[n]}" for n in sorted(counts)))
    print("  items of the episodes with more than one: "
          + (", ".join(f"{item} {n}" for item, n in retried_items.most_common()) or "none"))


if __name__ == "__main__":
    main()
