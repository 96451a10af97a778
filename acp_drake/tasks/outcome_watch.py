"""When a policy episode's outcome is settled, so that it can end before its full duration."""

from __future__ import annotations

import dataclasses as dc

from pydrake.systems.framework import Context


@dc.dataclass
class OutcomeWatch:
    """A policy episode may end once its outcome can no longer change for the better: a
    protective stop has tripped (the trial has failed), or the task's success condition has
    held for `settle_time` [s] without a break (the item stands, the vase is clean and the
    sponge off it). A negative `settle_time` never ends an episode early.

    The same rule ends every variant's trials, so it shortens evaluation without favouring any.
    """

    arms: list  # the station's arms (their admittance controllers report the trip)
    settle_time: float
    held_since: float | None = None  # when the success condition last became true

    def tripped(self, root: Context) -> bool:
        """Whether any arm's protective stop has tripped."""
        return any(bool(arm.admittance.GetOutputPort("force_violation").Eval(
            arm.admittance.GetMyContextFromRoot(root))[0]) for arm in self.arms)

    def finished(self, root: Context, success_now: bool) -> bool:
        """Called from the episode's monitor with whether the task succeeds at this instant."""
        if self.settle_time < 0.0:
            return False
        if self.tripped(root):
            return True
        t = root.get_time()
        if not success_now:
            self.held_since = None
            return False
        if self.held_since is None:
            self.held_since = t
        return t - self.held_since >= self.settle_time
