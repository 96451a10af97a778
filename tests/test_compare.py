"""Paired comparison of results files: counts, sign tests and the command's errors."""

from __future__ import annotations

import json

import pytest

from acp_drake.compare import main
from acp_drake.evaluation.pairing import pair, trials_by_key
from acp_drake.evaluation.stats import sign_test
from acp_drake.machine import machine_record


def results_file(path, outcomes: dict[str, list[bool]], seed_base: int = 1_000_000,
                 machine: dict | None = None):
    """A results file whose policies ran train_items seeds seed_base + k with these outcomes,
    on this machine (or the one given)."""
    trials = [{"policy_name": name, "scenario": "train_items", "seed": seed_base + k,
               "success": ok} for name, oks in outcomes.items() for k, ok in enumerate(oks)]
    path.write_text(json.dumps({"task": "flip", "seed_base": seed_base, "duration_s": 10.0,
                                "policy_settle_time_s": 2.0,
                                "machine": machine or machine_record(), "trials": trials}))
    return path


@pytest.mark.parametrize(("a", "b", "p"), [(11, 23, 0.0576), (14, 33, 0.00794), (0, 0, 1.0),
                                           (5, 5, 1.0), (0, 6, 0.03125)])
def test_sign_test_matches_exact_binomial_values(a, b, p):
    assert sign_test(a, b) == pytest.approx(p, abs=1e-4)
    assert sign_test(b, a) == pytest.approx(p, abs=1e-4)


def test_pairs_count_only_the_trials_both_ran():
    a = trials_by_key([{"policy_name": "a", "scenario": s, "seed": k, "success": ok}
                       for s, k, ok in [("x", 0, True), ("x", 1, True), ("x", 2, False),
                                        ("y", 0, False), ("y", 9, True)]])["a"]
    b = {("x", 0): True, ("x", 1): False, ("x", 2): True, ("y", 0): False, ("z", 5): True}
    p = pair(a, b)
    assert (p.both, p.a_only, p.b_only, p.neither, p.n) == (1, 1, 1, 1, 4)
    assert pair(a, b, scenario="y").n == 1


def test_compare_prints_paired_counts_across_files(tmp_path, capsys):
    one = results_file(tmp_path / "one.json", {"acp": [True] * 6 + [False] * 2,
                                               "stiff": [False] * 6 + [True, False]})
    two = results_file(tmp_path / "two.json", {"acp": [True, False] * 4})
    main([str(one), str(two)])
    out = capsys.readouterr().out
    assert "reference: one.json:acp (6/8 succeeded)" in out
    stiff = next(line for line in out.splitlines() if line.startswith("stiff"))
    assert stiff.split() == ["stiff", "8", "0", "6", "1", "1", f"{sign_test(6, 1):.3f}"]
    assert next(line for line in out.splitlines() if line.startswith("two.json:acp")).split()[
        1:5] == ["8", "3", "3", "1"]
    assert "note:" not in out  # one machine


def test_compare_notes_files_from_other_machines(tmp_path, capsys):
    one = results_file(tmp_path / "one.json", {"acp": [True, False]})
    other = {**machine_record(), "cpu_flags": "0" * 12}
    two = results_file(tmp_path / "two.json", {"stiff": [True, True]}, machine=other)
    main([str(one), str(two)])
    out = capsys.readouterr().out
    assert "stiff" in out and "do not record one machine" in out


@pytest.mark.parametrize("case", ["missing", "other_seed_base", "bad_reference", "one_policy"])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, case):
    one = results_file(tmp_path / "one.json", {"acp": [True], "stiff": [False]})
    argv = {"missing": [str(tmp_path / "none.json")],
            "other_seed_base": [str(one), str(results_file(tmp_path / "b.json", {"x": [True]},
                                                           seed_base=7))],
            "bad_reference": [str(one), "--reference", "ghost"],
            "one_policy": [str(results_file(tmp_path / "c.json", {"acp": [True]}))]}[case]
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error:")
    assert {"missing": "none.json", "other_seed_base": "seed_base", "bad_reference": "ghost",
            "one_policy": "only one policy"}[case] in err
