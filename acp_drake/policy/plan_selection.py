"""Choosing one plan among several sampled from the same observation (an execution setting).

A diffusion policy's plans are samples: from one observation it may plan to push on or to back
off, and re-planning every few waypoints can switch between such modes mid-motion. Drawing
`plan_samples` candidates per re-plan and keeping one of them is Bidirectional Decoding's
backward coherence (Liu et al., 2024) when the one kept lies nearest the plan it replaces
("coherent"), and a medoid when it lies nearest the other candidates ("consensus").
"coherent_consensus" adds the two distances, as Bidirectional Decoding adds backward coherence
and its forward contrast; with no weaker policy to contrast with, the forward term keeps only
its positive half, the mean distance to the other candidates.

Distances are between waypoint positions, reference and virtual target both, in metres, averaged
over arms and waypoints; orientations and stiffness do not enter.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

PLAN_SELECTIONS = ("coherent", "consensus", "coherent_consensus")


def plan_positions(reference: NDArray, virtual: NDArray) -> NDArray[np.float64]:
    """(..., arms, H, 7) world reference poses and virtual targets -> (..., arms, H, 2, 3)
    positions."""
    return np.stack([np.asarray(reference)[..., :3], np.asarray(virtual)[..., :3]], axis=-2)


def _summed_gaps(points: NDArray) -> NDArray[np.float64]:
    """(N,) each candidate's mean waypoint distance to every other, summed over the others."""
    gaps = np.linalg.norm(points[:, None] - points[None], axis=-1)  # (N, N, arms, H, 2)
    return gaps.reshape(len(points), len(points), -1).mean(axis=-1).sum(axis=1)


def _coherence_gaps(points: NDArray, previous: NDArray) -> NDArray[np.float64]:
    """(N,) each candidate's mean distance to the previous plan (arms, m, 2, 3) over its first
    m waypoints."""
    m = previous.shape[1]
    if m > points.shape[2]:
        raise ValueError(f"the previous plan covers {m} waypoints, more than the horizon "
                         f"{points.shape[2]}")
    gaps = np.linalg.norm(points[:, :, :m] - previous[None], axis=-1)  # (N, arms, m, 2)
    return gaps.reshape(len(points), -1).mean(axis=1)


def consensus_index(candidates: NDArray) -> int:
    """Index of the candidate (N, arms, H, 2, 3) with the least summed mean waypoint distance
    to the others (the first among equals)."""
    return int(np.argmin(_summed_gaps(np.asarray(candidates, dtype=float))))


def coherent_index(candidates: NDArray, previous: NDArray) -> int:
    """Index of the candidate (N, arms, H, 2, 3) whose first m waypoints lie nearest, on
    average, the previous plan's positions at the same times (arms, m, 2, 3), m <= H; with
    m = 0 the consensus candidate."""
    points, previous = np.asarray(candidates, dtype=float), np.asarray(previous, dtype=float)
    if previous.shape[1] == 0:
        return consensus_index(points)
    return int(np.argmin(_coherence_gaps(points, previous)))


def coherent_consensus_index(candidates: NDArray, previous: NDArray) -> int:
    """Index of the candidate (N, arms, H, 2, 3) with the least sum of its mean waypoint
    distance to the previous plan over the m waypoints both cover (arms, m, 2, 3) and its mean
    waypoint distance to the other candidates, averaged over them; with m = 0 the consensus
    candidate."""
    points, previous = np.asarray(candidates, dtype=float), np.asarray(previous, dtype=float)
    if previous.shape[1] == 0:
        return consensus_index(points)
    forward = _summed_gaps(points) / (len(points) - 1)
    return int(np.argmin(_coherence_gaps(points, previous) + forward))


def select_plan(plans: dict[str, NDArray], selection: str,
                previous: dict[str, NDArray] | None = None) -> int:
    """Index of the plan to execute among `plans` ({'reference_pose', 'virtual_target'}:
    (N, arms, H, 7) each, world). `previous` holds the replaced plan's reference poses and
    virtual targets (arms, m, 7) at the times of the first m new waypoints; without it (the
    first plan) "coherent" and "coherent_consensus" fall back to "consensus"."""
    if selection not in PLAN_SELECTIONS:
        raise ValueError(f"plan selection must be one of {PLAN_SELECTIONS}, got {selection!r}")
    points = plan_positions(plans["reference_pose"], plans["virtual_target"])
    if len(points) == 1:
        return 0
    if selection == "coherent" and previous is not None:
        return coherent_index(points, plan_positions(previous["reference_pose"],
                                                     previous["virtual_target"]))
    if selection == "coherent_consensus" and previous is not None:
        return coherent_consensus_index(points, plan_positions(previous["reference_pose"],
                                                               previous["virtual_target"]))
    return consensus_index(points)
