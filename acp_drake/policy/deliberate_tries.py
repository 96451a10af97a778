"""The demonstrations' deliberate first tries, which training may leave out.

Recovery demonstrations (wiping, `wipe.short_first_stroke_share`) begin with a first stroke
that the teacher stops part-way on purpose, and retry demonstrations (flipping,
`flip.weak_first_push_share`) with a first push too weak to tip the item, so that what follows,
a stroke back for the rest of the mark or a back-off and a harder push, is shown. A policy
trained on all of their samples learns the spoiled try as well, and from the states before it
nothing it observes says whether a full try or a spoiled one comes next: the ACPs trained so
stalled at the standoff or hovered behind the item's face (README "Vase wiping" and "Item
flipping"). With `train.skip_deliberate_tries` the samples of such an episode observed before
its first try was over (the first wipe ended, or the teacher first backed off; the episode's
recorded metrics) are left out of training, so the recovery is learned and the error is not;
the samples after it still see the spoiled try in their force and image history, as a policy
whose try failed would.
"""

from __future__ import annotations

import math

from acp_drake.errors import UserError

# The recorded end of the first try, per task's metric: the first wipe's (WipeEpisode) and the
# flipping teacher's first back-off (FlipEpisode).
TRY_END_METRICS = ("first_wipe_end_s", "first_retry_s")


def is_deliberate_try(teacher: dict) -> bool:
    """Whether an episode's `objects.teacher` attributes record a first try spoiled on purpose:
    a first stroke covering less than the whole mark, or a first push below the drawn one."""
    return any(teacher.get(key) is not None and float(teacher[key]) < 1.0
               for key in ("first_stroke_reach", "first_push_scale"))


def recovery_start(attrs: dict, where: str = "") -> float:
    """Time [s] from which the samples of a deliberate-try episode (its attributes `attrs`) are
    trained on: the end of its first try; +inf (none of them) where it never ended. A UserError
    where the episode does not record that time (stores collected before it was recorded)."""
    metrics = attrs.get("metrics", {})
    key = next((k for k in TRY_END_METRICS if k in metrics), None)
    if key is None:
        raise UserError(f"{where}: train.skip_deliberate_tries needs the end of the first try "
                        f"({' or '.join(TRY_END_METRICS)} in the episode's metrics), which "
                        "only episodes collected since it is recorded give")
    end = metrics[key]
    return math.inf if end is None else float(end)
