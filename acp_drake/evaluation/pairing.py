"""Paired comparison of evaluated policies: every policy runs on the same scenarios and seeds,
so two policies' trials pair up on (scenario, seed), and only the discordant pairs (one
succeeds, the other fails) measure the difference between them."""

from __future__ import annotations

import dataclasses as dc
from collections.abc import Mapping


@dc.dataclass(frozen=True)
class Pairing:
    """Two policies on their common trials: the four outcome counts."""

    both: int
    a_only: int
    b_only: int
    neither: int

    @property
    def n(self) -> int:
        return self.both + self.a_only + self.b_only + self.neither


TrialKey = tuple[str, int]  # (scenario, seed)


def trials_by_key(trials: list[dict]) -> dict[str, dict[TrialKey, bool]]:
    """Per policy_name: success of each (scenario, seed) trial."""
    out: dict[str, dict[TrialKey, bool]] = {}
    for t in trials:
        out.setdefault(t["policy_name"], {})[(t["scenario"], int(t["seed"]))] = bool(t["success"])
    return out


def pair(a: Mapping[TrialKey, bool], b: Mapping[TrialKey, bool],
         scenario: str | None = None) -> Pairing:
    """The outcome counts of A and B on the trials both ran (of one scenario, if given)."""
    common = [k for k in a if k in b and (scenario is None or k[0] == scenario)]
    both = sum(a[k] and b[k] for k in common)
    a_only = sum(a[k] and not b[k] for k in common)
    b_only = sum(b[k] and not a[k] for k in common)
    return Pairing(both, a_only, b_only, len(common) - both - a_only - b_only)
