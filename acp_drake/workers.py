"""Worker processes of `collect` and `evaluate`: spawned, one thread each in their math
libraries, Ctrl-C left to the parent.

A spawned child loads numpy (and its OpenBLAS) while it unpickles its first function, before
any initializer can run, and OpenBLAS sizes its thread pool from the environment when it
loads. Without a limit in the child's environment from the start, each worker keeps a second
BLAS thread that spins beside the simulation: on an idle 2-core machine, 3 simulated seconds
of a flipping policy rollout took 16.3 s of CPU against 11.0 s with one thread
(bench/bench_rollout.py). So the limits are put in the environment that the children inherit.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import signal
from collections.abc import Callable

# What OpenMP, OpenBLAS and MKL (numpy, scipy, torch) read when they load.
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def ignore_sigint() -> None:
    """A worker leaves Ctrl-C to the parent, which stops it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def spawn_executor(workers: int, initializer: Callable[[], None] = ignore_sigint,
                   ) -> cf.ProcessPoolExecutor:
    """A ProcessPoolExecutor of `workers` spawned processes with one thread each in their math
    libraries. The executor starts its workers as work is submitted, at any time, so the
    limits are set in this process's environment for good: its own libraries are loaded
    already and keep their threads; every process it starts from now on inherits them."""
    os.environ.update(dict.fromkeys(THREAD_VARIABLES, "1"))
    return cf.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                                  initializer=initializer)
