"""What an episode's attributes say about its scene: the drawn objects, as plain values."""

from __future__ import annotations

from typing import Any

import numpy as np
from pydrake.math import RigidTransform

from acp_drake.tasks.flip_episode import FlipEpisode
from acp_drake.tasks.vase import remaining_area_cm2
from acp_drake.tasks.wipe import MARK_SIZE_OF_SCENARIO
from acp_drake.tasks.wipe_episode import WipeEpisode


def pose7(X: RigidTransform) -> list[float]:
    """[x, y, z, qw, qx, qy, qz] of a transform."""
    return [*X.translation().tolist(), *X.rotation().ToQuaternion().wxyz().tolist()]


def describe_objects(episode: WipeEpisode | FlipEpisode) -> dict[str, Any]:
    """The episode's drawn scene as plain values: vase and mark (wipe) or item and fixture
    (flip), their initial poses, and the teacher's style."""
    scene = episode.scene
    if isinstance(episode, WipeEpisode):
        mark = scene.mark_initial if scene.mark_initial is not None else scene.mark
        return {
            "vase": {"height": scene.shape.height, "radii": list(scene.shape.radii),
                     "pose": pose7(scene.X_WV),
                     "mass": episode.scenario.wipe.vase_mass, "mu": episode.scenario.wipe.vase_mu},
            "mark": {"size": MARK_SIZE_OF_SCENARIO[episode.scenario.wipe.scenario],
                     "rgba": list(mark.rgba), "cells": int(np.count_nonzero(mark.dirty)),
                     "area_cm2": remaining_area_cm2(mark), "strokes": len(mark.strokes),
                     "brush_width": mark.brush_width, "theta_centre": mark.theta_centre},
            "teacher": {"press_force": scene.press_force, "stroke_speed": scene.stroke_speed,
                        "first_stroke_reach": scene.first_stroke_reach},
        }
    return {
        "item": scene.item, "item_pose": pose7(scene.X_WI),
        "fixture": scene.fixture, "fixture_pose": pose7(scene.X_WF),
        "fixture_xy_yaw": list(scene.fixture_pose), "gap": scene.gap,
        "teacher": scene.style,
    }
