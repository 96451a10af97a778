"""The wiping arm's first-contact height, the target of an optional auxiliary training loss.

A wiping policy must read from its camera how high the mark is while the hand is still away
from the vase (README "Vase wiping"). With `PolicyConfig.contact_height_weight` > 0 training
adds a regression, from camera 0's newest frame token, of the height of the wiping arm's first
contact minus its height now, on the samples before that contact. It uses the demonstrations'
own recordings (no scene state), only in training; deployed, the policy is unchanged.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

CONTACT_FORCE = 2.0  # a contact: the sensor force above this [N] ...
CONTACT_TIME = 0.3  # ... for this long [s] (the hand's accelerations show up only briefly)
HEIGHT_SCALE = 0.02  # [m]: the target is regressed in units of this (about its spread)


def first_contact(wrench: NDArray, rate: float) -> int | None:
    """Index of the first wrench sample (rows of (L, 6) at `rate` Hz) that starts CONTACT_TIME
    above CONTACT_FORCE, or None if there is none."""
    pressed = np.linalg.norm(np.asarray(wrench)[:, :3], axis=1) > CONTACT_FORCE
    run = max(1, int(round(CONTACT_TIME * rate)))
    if len(pressed) < run:
        return None
    held = np.convolve(pressed, np.ones(run), mode="valid") >= run
    return int(np.argmax(held)) if held.any() else None


def first_contact_height(time: NDArray, pose: NDArray, wrench: NDArray, wrench_origin: float,
                         rate: float) -> tuple[float, float] | None:
    """(time [s], height (pose z) [m]) of an arm's first contact, from its poses (N, 7) at
    `time` and its wrench grid at `rate` Hz from `wrench_origin`; None if it never touches."""
    index = first_contact(wrench, rate)
    if index is None:
        return None
    t_contact = wrench_origin + index / rate
    return t_contact, float(pose[min(int(np.searchsorted(time, t_contact)), len(time) - 1), 2])


def contact_height_targets(contact: tuple[float, float] | None, t: NDArray,
                           height_now: NDArray) -> tuple[NDArray, NDArray]:
    """(target [m], mask) at the sample times `t`, where the arm is at `height_now`: the first
    contact's height (`first_contact_height`) minus the height now, and whether t comes before
    that contact (only those samples are trained on; an episode without contact has none)."""
    t = np.asarray(t, dtype=float)
    if contact is None:
        return np.zeros(len(t)), np.zeros(len(t), dtype=bool)
    t_contact, height = contact
    return height - np.asarray(height_now, dtype=float), t < t_contact
