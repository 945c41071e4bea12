"""How a replan reaches the feedback law: run where (an executor), taken over when (a step).

A replan triggered at step t from the measured state x_t either takes over at once (`take_over`
0: the synchronous replan of the paper, solved before step t's control) or k steps later: it is
planned from the state the vehicle is predicted to reach at t + k under the current nominal
(`warmstart.ahead`), and its nominal and gains replace the episode's at the start of step t + k,
while the steps t … t + k − 1 keep the feedback about the current nominal. At most one replan of
an episode is in flight.

Where its solve runs is the `Executor`'s business. `Inline` solves it at once, in the caller's
thread: with a fixed take-over the closed loop is then the same however long a solve takes, which
the model-plant Monte Carlo and a lockstep vehicle need. An executor that solves beside the loop
(a worker thread, `tpfc.app.runtime.replan_worker`) lets the feedback serve every state meanwhile.
If it `waits`, the take-over step waits for the solve (lockstep: still deterministic); if not, a
replan not finished by its take-over step is late: it takes over at the first step it is ready,
re-aligned to that step (its nominal from there on: every tail of an optimal plan is the optimal
plan from its own start), and is counted.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, Protocol, TypeVar

R = TypeVar("R")
R_co = TypeVar("R_co", covariant=True)


class Ticket(Protocol[R_co]):
    """A submitted job: whether it has finished, and its result (waiting for it if need be)."""

    def done(self) -> bool: ...

    def result(self) -> R_co: ...


class Executor(Protocol):
    """Runs the replans of a policy. `waits`: a take-over step waits for a replan not finished."""

    @property
    def waits(self) -> bool: ...

    def submit(self, job: Callable[[], R]) -> Ticket[R]: ...


class Finished(Generic[R]):
    """The ticket of a job run already."""

    def __init__(self, value: R) -> None:
        self.value = value

    def done(self) -> bool:
        return True

    def result(self) -> R:
        return self.value


class Inline:
    """Solves each replan when it is submitted, in the caller's thread."""

    waits = True

    def submit(self, job: Callable[[], R]) -> Ticket[R]:
        return Finished(job())


@dataclass(frozen=True, kw_only=True)
class Pending(Generic[R]):
    """An episode's replan in flight: triggered at `trigger`, due to take over at `step`."""

    trigger: int
    step: int
    ticket: Ticket[R]
