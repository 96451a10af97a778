"""Reading results files back: a valid one reads, anything else is a one-line UserError."""

from __future__ import annotations

import json

import pytest

from acp_drake.errors import UserError
from acp_drake.evaluation.results_file import read_results

TRIAL = {"policy_name": "acp", "scenario": "small_mark", "seed": 1010000, "success": True}


def test_reads_a_results_file_of_its_task(tmp_path):
    path = tmp_path / "wipe.json"
    path.write_text(json.dumps({"task": "wipe", "trials": [TRIAL]}))
    assert read_results(path, task="wipe")["trials"] == [TRIAL]
    assert read_results(path)["task"] == "wipe"


@pytest.mark.parametrize(("content", "message"), [
    (None, "No such file"),
    ("{not json", "cannot read the trials"),
    (json.dumps({"task": "wipe"}), "trials"),
    (json.dumps({"task": "wipe", "trials": {"a": 1}}), "not a list"),
    (json.dumps({"task": "wipe", "trials": [{"policy_name": "acp", "seed": 1}]}),
     "lacks scenario, success"),
    (json.dumps({"task": "flip", "trials": [TRIAL]}), "task 'flip', not 'wipe'"),
])
def test_anything_else_is_a_one_line_user_error(tmp_path, content, message):
    path = tmp_path / "r.json"
    if content is not None:
        path.write_text(content)
    with pytest.raises(UserError, match=message) as error:
        read_results(path, task="wipe")
    assert "\n" not in str(error.value)
