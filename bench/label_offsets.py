"""How far a labelled store's virtual targets sit from the measured pose while in contact.

    python bench/label_offsets.py STORE.zarr [--arm 0]

Over every sample of the successful episodes whose stiffness label is below k_max (the label
rule saw a force above f_min), prints the percentiles of the stiffness k and of the offset
|virtual target - measured position| and of the labelled force k times that offset (the
filtered force the label rule saw), and the shares of samples at k_min, above 1000 N/m and
within 3 mm. A policy executes force as k times an offset: where labels put most of the
contact at high k and a millimetre of offset, a millimetre of error in a predicted target is
a newton or more of force.
"""

from __future__ import annotations

import argparse

import numpy as np
import zarr

from acp_drake.dataset.labelling import settings_from_attrs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("store")
    parser.add_argument("--arm", type=int, default=0)
    args = parser.parse_args()

    root = zarr.open_group(args.store, mode="r")
    stiffness, offsets, params = [], [], None
    for name in sorted(k for k in root.group_keys() if k.startswith("episode_")):
        episode = root[name]
        if not episode.attrs["success"]:
            continue
        if params is None:  # the arm's own settings where the store gives it any
            params = settings_from_attrs(episode.attrs["labels"]).for_arm(args.arm)
        arm = f"robot{args.arm}"
        k = episode[f"{arm}/stiffness"][:]
        offset = np.linalg.norm(episode[f"{arm}/virtual_target"][:, :3]
                                - episode[f"{arm}/pose"][:, :3], axis=1)
        contact = k < params.k_max - 1e-6
        stiffness.append(k[contact])
        offsets.append(offset[contact])
    if params is None:
        raise SystemExit(f"{args.store}: no labelled successful episodes")
    k, offset = np.concatenate(stiffness), 1000.0 * np.concatenate(offsets)
    print(f"{args.store}, arm {args.arm}: {len(k)} samples in contact; labels f_min "
          f"{params.f_min} N, f_max {params.f_max} N, k {params.k_min}-{params.k_max} N/m")
    force = k * offset / 1000.0
    for q in (10, 25, 50, 75, 90):
        print(f"  {q:2d} %: k {np.percentile(k, q):6.0f} N/m, offset "
              f"{np.percentile(offset, q):5.1f} mm, force {np.percentile(force, q):4.1f} N")
    print(f"  at k_min {100 * np.mean(k <= params.k_min + 1e-6):.0f} %, above 1000 N/m "
          f"{100 * np.mean(k > 1000):.0f} %, offset within 3 mm {100 * np.mean(offset < 3):.0f} %")


if __name__ == "__main__":
    main()
