"""Replans beside the control loop: a worker thread solves them while the feedback serves states.

A thread is enough: CasADi releases the GIL while its compiled functions run (the NLP solve, the
gain recursion), which is nearly all of a replan, so a feedback step on the main thread waits at
most for the worker's short stretches of Python between them (`benchmarks/replan_latency.py`
measures both). The worker solves one replan at a time; the policy keeps at most one in flight
per episode (`controllers.takeover`). On Linux the worker thread runs at a lower priority (nice
+10) than the loop: on a machine whose cores are all busy — the vehicle's physics, the loop, the
solve — the scheduler then gives a state's answer the core before the replan.

`beside_the_loop` puts a replanning policy's solves on a worker for one episode, its solvers
compiled first (a compilation is no replan's business): in real time
(`waits=False`) a replan takes over at least one step after its trigger, and one not finished by
then is late (re-aligned and counted); with `waits=True` (a lockstep vehicle, which waits for its
control anyway) the take-over step waits for the solve, so the trajectory is the one the
model-plant runner computes with the same take-over. A policy that does not replan is left as
it is.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager
from typing import TypeVar

from tpfc.controllers.policy import Policy
from tpfc.controllers.replanning import Replanning

R = TypeVar("R")
NICE = 10  # the worker thread's niceness above the loop's


def _yield_to_the_loop() -> None:
    """Lower the calling thread's priority (Linux, where a thread is a task of its own)."""
    if sys.platform == "linux":
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), NICE)


class ReplanWorker:
    """An executor of replans on one worker thread (`controllers.takeover.Executor`)."""

    def __init__(self, *, waits: bool) -> None:
        self._waits = waits
        self._pool = ThreadPoolExecutor(
            max_workers=1, thread_name_prefix="tpfc-replan", initializer=_yield_to_the_loop
        )

    @property
    def waits(self) -> bool:
        return self._waits

    def submit(self, job: Callable[[], R]) -> Future[R]:
        return self._pool.submit(job)

    def close(self) -> None:
        """Wait for the replan being solved, if any, and drop those not started."""
        self._pool.shutdown(wait=True, cancel_futures=True)


@contextmanager
def beside_the_loop(policy: Policy, *, waits: bool) -> Iterator[Policy]:
    """The policy with its replans solved on a worker while the block runs (module docstring);
    its executor and rule are restored afterwards."""
    if not isinstance(policy, Replanning):
        yield policy
        return
    policy.build()
    executor, rule = policy.executor, policy.rule
    worker = ReplanWorker(waits=waits)
    policy.executor = worker
    if rule.take_over == 0 and not waits:  # real time: the state waiting now cannot wait for a solve
        policy.rule = dataclasses.replace(rule, take_over=1)
    elif rule.take_over == 0:  # lockstep with the synchronous take-over: nothing to do beside the loop
        policy.executor = executor
    try:
        yield policy
    finally:
        worker.close()
        policy.executor, policy.rule = executor, rule
