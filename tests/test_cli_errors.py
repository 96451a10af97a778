"""`python -m acp_drake.run` on bad input: one clear error line on stderr, exit status 2, no
traceback; and a short valid run that writes its summary.

Each case is a subprocess that imports Drake (a few seconds), so all of them are started at
once by a module fixture and each test checks its own finished process.
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

TIMEOUT_S = 180
COMMON = ["--no-meshcat", "--duration", "0.2"]

BROKEN_YAML = """\
task: wipe
arms: [
  - name: ur5e
    tool: : sponge
"""

INVALID_SDF = """\
<?xml version="1.0"?>
<sdf version="1.9">
  <model name="bad">
    <link name="a"><inertial><mass>0.1</mass></inertial>
  </model>
"""

ASYMMETRIC = "[1000, 50, 0, 0, 1000, 0, 0, 0, 1000]"
INDEFINITE = "[1000, 0, 0, 0, 1000, 0, 0, 0, -200]"


@dataclass
class Case:
    args: list[str]
    # every string must appear in the error line
    names: tuple[str, ...]


def error_cases(tmp: Path) -> dict[str, Case]:
    broken_yaml = tmp / "broken.yaml"
    broken_yaml.write_text(BROKEN_YAML)
    bad_sdf = tmp / "bad_model.sdf"
    bad_sdf.write_text(INVALID_SDF)
    missing_dir = tmp / "no_such_folder"
    return {
        "unknown-task": Case(["--task", "juggle"], ("--task", "juggle")),
        "unknown-task-in-scenario": Case(["--scenario_text", "{task: juggle}"],
                                         ("unknown task", "juggle")),
        "malformed-yaml-file": Case(["--scenario_file", str(broken_yaml)],
                                    ("malformed", str(broken_yaml))),
        # the unknown field comes from --scenario_text, so the message must point there
        "unknown-field-in-text": Case(["--scenario_text", "{bogus_field: 3}"],
                                      ("bogus_field", "--scenario_text")),
        "model-does-not-parse": Case(
            ["--scenario_text",
             f"{{directives: [{{add_model: {{name: bad, file: '{bad_sdf.as_uri()}'}}}}]}}"],
            ("bad_model.sdf", "pars")),
        "asymmetric-stiffness": Case(
            ["--scenario_text", f"{{script: {{stiffness_override: {ASYMMETRIC}}}}}"],
            ("stiffness_override", "not symmetric")),
        "indefinite-stiffness": Case(
            ["--scenario_text", f"{{script: {{stiffness_override: {INDEFINITE}}}}}"],
            ("stiffness_override", "not positive semi-definite")),
        "negative-mass": Case(
            ["--scenario_text",
             "{arms: [{name: ur5e, tool: sponge, admittance: {mass: -1}}]}"],
            ("admittance.mass", "positive", "-1")),
        "summary-folder-missing": Case(["--summary", str(missing_dir / "summary.json")],
                                       ("does not exist", str(missing_dir))),
        "negative-seed": Case(["--seed", "-1"], ("random seed", "-1")),
        "massless-vase": Case(["--task", "wipe", "--policy", "teacher", "--scenario_text",
                               "{wipe: {vase_mass: 0}}"], ("wipe.vase_mass", "> 0")),
    }


@dataclass
class Result:
    returncode: int
    stdout: str
    stderr: str


def _start(args: list[str]) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "acp_drake.run", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            stdin=subprocess.DEVNULL)


def _finish(proc: subprocess.Popen) -> Result:
    try:
        out, err = proc.communicate(timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        pytest.fail(f"timed out after {TIMEOUT_S} s: {proc.args}\n{err[-2000:]}")
    return Result(proc.returncode, out, err)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """All cases (and the valid run) run concurrently; name -> (Case or summary path, Result)."""
    tmp = tmp_path_factory.mktemp("cli")
    cases = error_cases(tmp)
    summary = tmp / "summary.json"
    procs = {name: _start([*case.args, *COMMON]) for name, case in cases.items()}
    procs["valid"] = _start(["--duration", "0.3", "--no-meshcat", "--summary", str(summary)])
    try:
        results = {name: _finish(proc) for name, proc in procs.items()}
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    return {"cases": cases, "summary": summary, "results": results}


ERROR_CASES = sorted([
    "unknown-task", "unknown-task-in-scenario", "malformed-yaml-file", "unknown-field-in-text",
    "model-does-not-parse", "asymmetric-stiffness", "indefinite-stiffness", "negative-mass",
    "summary-folder-missing", "negative-seed", "massless-vase",
])


def test_error_case_list_is_complete(tmp_path) -> None:
    assert sorted(error_cases(tmp_path)) == ERROR_CASES


@pytest.mark.parametrize("name", ERROR_CASES)
def test_bad_input_gives_one_error_line_and_status_2(runs, name) -> None:
    case, result = runs["cases"][name], runs["results"][name]
    context = f"args={case.args}\nstderr={result.stderr!r}"
    assert "Traceback" not in result.stderr, context
    assert result.returncode == 2, context
    # splitlines() also splits on carriage returns, as a log file or terminal shows them
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, context
    message = lines[0]
    assert "error" in message.lower(), context
    for expected in case.names:
        assert expected in message, f"{expected!r} not named\n{context}"


def test_short_valid_run_writes_summary(runs) -> None:
    result, summary = runs["results"]["valid"], runs["summary"]
    assert result.returncode == 0, result.stderr[-3000:]
    assert "Traceback" not in result.stderr
    data = json.loads(summary.read_text())
    assert set(data) >= {"task", "policy", "seed", "sim_time_s", "wall_time_s",
                         "real_time_factor", "peak_force_N", "force_limit_tripped"}
    assert data["task"] == "wipe"
    assert data["policy"] == "acp"  # the shipped wiping policy is the default
    assert data["policy_file"] == "policies/wipe/acp.pt"
    assert data["seed"] == 0
    assert data["sim_time_s"] == pytest.approx(0.3, abs=1e-6)
    assert data["wall_time_s"] > 0
    assert data["real_time_factor"] == pytest.approx(data["sim_time_s"] / data["wall_time_s"])
    assert data["peak_force_N"] >= 0
    assert data["force_limit_tripped"] is False
    assert not list(summary.parent.glob(".summary.json.*"))  # no temporary file left behind
