"""Confidence intervals of success rates: few trials per scenario make them wide, so every
reported rate carries one."""

from __future__ import annotations

from scipy.stats import binomtest


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion, as fractions in [0, 1]; it stays
    inside [0, 1] and is not degenerate at 0 or n successes, unlike the normal approximation."""
    if n < 1 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n and n >= 1, got {successes}/{n}")
    ci = binomtest(successes, n).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


def sign_test(a_only: int, b_only: int) -> float:
    """Two-sided exact sign test (McNemar's exact test) of paired trials: the p-value of
    `a_only` trials won by A alone against `b_only` won by B alone, if either were equally
    likely; trials both won or both lost say nothing about the difference."""
    if a_only < 0 or b_only < 0:
        raise ValueError(f"counts must not be negative, got {a_only}, {b_only}")
    n = a_only + b_only
    return 1.0 if n == 0 else float(binomtest(a_only, n).pvalue)
