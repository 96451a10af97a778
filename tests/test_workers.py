"""Worker pools: spawned processes start with one thread in their math libraries."""

from __future__ import annotations

import os
import signal
import sys

import pytest

from acp_drake.workers import THREAD_VARIABLES, spawn_executor


def probe_worker() -> dict:
    """In a worker: the thread limits it started with, its threads after a large matrix product
    (which OpenBLAS would split across threads) and its Ctrl-C handler."""
    import numpy as np

    a = np.random.default_rng(0).normal(size=(400, 400))
    for _ in range(5):
        a = a @ a / 400.0
    return {"limits": {name: os.environ.get(name) for name in THREAD_VARIABLES},
            "threads": len(os.listdir(f"/proc/{os.getpid()}/task")),
            "sigint_ignored": signal.getsignal(signal.SIGINT) == signal.SIG_IGN}


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="counts threads in /proc")
def test_spawned_workers_are_single_threaded_and_leave_ctrl_c_to_the_parent(monkeypatch):
    for name in THREAD_VARIABLES:
        monkeypatch.setenv(name, "4")  # what a user may have set for the parent
    executor = spawn_executor(1)
    try:
        result = executor.submit(probe_worker).result(timeout=120)
    finally:
        executor.shutdown(wait=True)
    assert result["limits"] == dict.fromkeys(THREAD_VARIABLES, "1")
    assert result["threads"] == 1
    assert result["sigint_ignored"]
