"""The results table of an evaluation: success per policy, per scenario and overall, with 95 %
Wilson intervals and the failure reasons counted (the paper's Tables I and II)."""

from __future__ import annotations

import collections
from collections.abc import Iterable, Sequence

from acp_drake.evaluation.stats import wilson_interval

CRASH = "crash"


def failure_reason(trial: dict) -> str | None:
    """The failure's kind, as counted: the task's failure name ("force_limit", "dropped",
    "stuck", "mark_left", ...), "crash" for any exception, None for a success."""
    if trial.get("success"):
        return None
    failure = trial.get("failure")
    if failure is None:
        return "unknown"
    return CRASH if str(failure).startswith(CRASH) else str(failure)


def rate(trials: Sequence[dict]) -> dict:
    """{success_pct, ci95_pct: [lo, hi], n, successes} of a non-empty list of trials."""
    n = len(trials)
    successes = sum(bool(t.get("success")) for t in trials)
    lo, hi = wilson_interval(successes, n)
    return {"success_pct": 100.0 * successes / n, "ci95_pct": [100.0 * lo, 100.0 * hi],
            "n": n, "successes": successes}


def count_failures(trials: Iterable[dict]) -> dict[str, int]:
    """How often each failure reason occurred, most frequent first."""
    counts = collections.Counter(failure_reason(t) for t in trials)
    counts.pop(None, None)
    return dict(counts.most_common())


def aggregate(trials: Sequence[dict]) -> dict:
    """{policy_name: {overall, per_scenario: {scenario: rate + failures}, failures}}, in the
    order policies and scenarios first appear among the trials."""
    by_policy: dict[str, dict[str, list[dict]]] = {}
    for trial in trials:
        scenarios = by_policy.setdefault(trial["policy_name"], {})
        scenarios.setdefault(trial["scenario"], []).append(trial)
    table = {}
    for policy, scenarios in by_policy.items():
        everything = [t for group in scenarios.values() for t in group]
        table[policy] = {
            "overall": rate(everything),
            "per_scenario": {name: {**rate(group), "failures": count_failures(group)}
                             for name, group in scenarios.items()},
            "failures": count_failures(everything),
        }
    return table


def _cell(entry: dict) -> str:
    lo, hi = entry["ci95_pct"]
    return f"{entry['success_pct']:.0f} % [{lo:.0f}–{hi:.0f}]"


def format_columns(rows: Sequence[Sequence[str]]) -> list[str]:
    """Rows of cells as left-aligned text columns, the first row a header underlined."""
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip()
             for row in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return lines


def format_table(table: dict, scenarios: Sequence[str]) -> str:
    """A plain-text table: rows the scenarios and "overall", columns the policies, cells
    "success % [95 % interval]"; then each policy's failures."""
    policies = list(table)
    rows = [["scenario", *policies]]
    for name in scenarios:
        rows.append([name, *(_cell(table[p]["per_scenario"][name])
                             if name in table[p]["per_scenario"] else "–" for p in policies)])
    rows.append(["overall", *(_cell(table[p]["overall"]) for p in policies)])
    lines = format_columns(rows)
    n = {table[p]["overall"]["n"] for p in policies}
    lines.append(f"success % [95 % Wilson interval]; trials per policy: "
                 f"{'/'.join(map(str, sorted(n)))}")
    for p in policies:
        failures = table[p]["failures"]
        text = ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in failures.items()) or "none"
        lines.append(f"failures of {p}: {text}")
    return "\n".join(lines)
