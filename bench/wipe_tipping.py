"""Which wiping scenes the teacher failed: a collection's attempts binned by how hard the drawn
push would tip the vase.

    python bench/wipe_tipping.py data/wipe.zarr

The tipping ratio of a scene is the teacher's drawn push times the mark's height over the
vase's weight times its foot's radius: the push's moment about the foot's edge over the moment
that keeps the vase standing. The store's attempts (stored episodes and the failures its
collection runs recorded) are redrawn from their seeds, so this reads no simulation and runs in
seconds. Prints, per ratio bin, the attempts, failures and their kinds, and how today's teacher
(`untipping_press_force`) would press on the same scenes.
"""

from __future__ import annotations

import argparse
import collections
from pathlib import Path

import numpy as np
import zarr

from acp_drake.config import default_scenario_file, load_scenario
from acp_drake.tasks.wipe import draw_scene, foot_radius
from acp_drake.tasks.wipe_teacher import TIP_MARGIN, tipping_ratio, untipping_press_force

BINS = (0.0, 0.5, 0.6, 0.8, 1.0, np.inf)


def pushes(config, seed: int) -> tuple[float, float, float]:
    """(tipping ratio of the drawn push, drawn push [N], today's teacher's push [N]) for the
    scene of `seed`."""
    scene = draw_scene(config, np.random.default_rng(seed))
    args = (scene.shape, scene.mark, config.vase_mass, foot_radius(scene.shape))
    return (tipping_ratio(scene.press_force, *args), scene.press_force,
            untipping_press_force(scene.press_force, *args))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("store", help="a wiping store written by `python -m acp_drake.collect`")
    args = parser.parse_args()
    if not (Path(args.store) / "zarr.json").is_file():
        parser.error(f"{args.store}: not a zarr store")
    root = zarr.open_group(args.store, mode="r")
    runs = root.attrs.get("collection", {}).get("runs", {})
    outcome = {int(root[name].attrs["seed"]): "success" for name in root.group_keys()}
    scenarios = {run["params"]["scenario"] for run in runs.values()}
    for run in runs.values():
        for failed in run.get("failed", {}).values():
            outcome[int(failed["seed"])] = failed["failure"]
    if root.attrs.get("task") != "wipe" or scenarios - {"train"}:
        parser.error(f"{args.store}: expected a store of `train` wiping demonstrations")
    config = load_scenario(filename=default_scenario_file("wipe", bimanual=True)).wipe
    config.scenario = "train"
    drawn = {seed: pushes(config, seed) for seed in sorted(outcome)}
    print(f"{len(outcome)} attempts (seeds {min(outcome)}-{max(outcome)}), "
          f"{sum(o != 'success' for o in outcome.values())} failed")
    for lo, hi in zip(BINS[:-1], BINS[1:], strict=True):
        seeds = [s for s, (r, _, _) in drawn.items() if lo <= r < hi]
        kinds = collections.Counter(outcome[s] for s in seeds if outcome[s] != "success")
        print(f"  tipping ratio {lo:.1f}-{hi:.1f}: {len(seeds):4d} attempts, "
              f"{sum(kinds.values()):3d} failed {dict(kinds)}")
    _, push, used = (np.array(column) for column in zip(*drawn.values(), strict=True))
    print(f"today's teacher (ratio capped at {TIP_MARGIN}) presses more lightly on "
          f"{np.mean(used < push - 1e-9):.0%} of these scenes: median {np.median(used):.1f} N "
          f"instead of {np.median(push):.1f} N, range {used.min():.1f}-{used.max():.1f} N")


if __name__ == "__main__":
    main()
