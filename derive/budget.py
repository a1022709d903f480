"""Time budgets of the checks (issue 23): a check that runs over its budget is undecided (``??``,
its reason naming the budget), never an unbounded hang.

Every check of :mod:`derive.derivation` (and the forming of the cross-agent regressors, and each
theorem pair per estimate structure) runs under :func:`limit`: at most ``per_check`` seconds
(``ELSYNC_CHECK_SECONDS``, default :data:`CHECK_SECONDS`), and no more than what is left of the
derivation's total (``ELSYNC_DERIVE_SECONDS``, default :data:`DERIVE_SECONDS`); once the total is
spent the remaining checks are not attempted (undecided, saying so). ``0`` switches a budget off.

The deterministic work budgets of the exact engine (term products, :mod:`derive.exact.ring`)
decide first and reproducibly; these wall-clock budgets are the backstop for what they do not
count (SymPy's normal forms, gcds), so an outcome they produce depends on the machine: the
reason says so, and the shipped systems finish far inside them (docs/derivation.md, "Proof
time"). The timer is ``SIGALRM`` (POSIX, the main thread only; elsewhere the checks run
unbounded), and it interrupts Python code between bytecodes: one long call inside a C extension
(a SymEngine expansion) ends before the check stops.

>>> b = Budget(per_check=5, total=8)
>>> b.seconds_for_next() == 5
True
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

CHECK_SECONDS = 60.0
DERIVE_SECONDS = 600.0
CHECK_ENV = "ELSYNC_CHECK_SECONDS"
DERIVE_ENV = "ELSYNC_DERIVE_SECONDS"


class OverBudget(BaseException):
    """Raised inside a check when its time budget ran out (a BaseException, so that no
    ``except Exception`` of the algebra swallows it); :class:`Budget` turns it into an
    undecided outcome."""


def _seconds(env: str, default: float) -> float:
    text = os.environ.get(env, "").strip()
    if not text:
        return default
    try:
        value = float(text)
    except ValueError:
        return default
    return value if value >= 0 else default


def available() -> bool:
    """Whether :func:`limit` can interrupt here (SIGALRM in the main thread)."""
    return hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread()


@contextmanager
def limit(seconds: float) -> Iterator[None]:
    """Raise :class:`OverBudget` in the block after ``seconds`` of wall time (no limit when
    ``seconds <= 0`` or :func:`available` is False). A timer set outside is restored."""
    if seconds <= 0 or not available():
        yield
        return
    armed = [True]

    def ring(_signum: int, _frame: object) -> None:
        if armed[0]:
            armed[0] = False
            raise OverBudget

    previous = signal.signal(signal.SIGALRM, ring)
    outer, _ = signal.getitimer(signal.ITIMER_REAL)
    start = time.monotonic()
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        armed[0] = False
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
        if outer > 0:  # an outer timer: give it back what is left of it (at least a tick)
            signal.setitimer(signal.ITIMER_REAL, max(outer - (time.monotonic() - start), 1e-3))


class Budget:
    """The time budgets of one derivation (module docstring)."""

    def __init__(self, per_check: float | None = None, total: float | None = None) -> None:
        self.per_check = _seconds(CHECK_ENV, CHECK_SECONDS) if per_check is None else per_check
        self.total = _seconds(DERIVE_ENV, DERIVE_SECONDS) if total is None else total
        self.start = time.monotonic()

    def left(self) -> float:
        """Seconds left of the total (inf without a total)."""
        if self.total <= 0:
            return float("inf")
        return self.total - (time.monotonic() - self.start)

    def seconds_for_next(self) -> float:
        """The limit of the next check: its own budget, within what is left of the total
        (0: no limit)."""
        own = self.per_check if self.per_check > 0 else float("inf")
        s = min(own, self.left())
        return 0.0 if s == float("inf") else s

    def spent(self) -> bool:
        """True when the total is used up (the next checks are not attempted)."""
        return self.left() <= 0

    def reason(self, what: str, seconds: float) -> str:
        """Why ``what`` is undecided: it ran past ``seconds`` (naming the budget)."""
        by_total = self.per_check <= 0 or (self.total > 0 and seconds < self.per_check - 1e-9)
        if by_total:
            return (f"{what}: over the time budget: the derivation's {self.total:g} s "
                    f"({DERIVE_ENV}) ran out after {seconds:.3g} s of it (wall clock: the "
                    "outcome depends on the machine)")
        return (f"{what}: over the time budget of {self.per_check:g} s per check ({CHECK_ENV}; "
                "wall clock: the outcome depends on the machine)")

    def not_attempted(self, what: str) -> str:
        """Why ``what`` was not attempted: the total was spent before it."""
        return (f"{what}: not attempted: the derivation's time budget of {self.total:g} s "
                f"({DERIVE_ENV}) was spent before it (undecided)")

    def record(self, seconds: float) -> dict[str, int]:
        """The ``Decision.budget`` of a check stopped by this budget."""
        return {"seconds": int(round(seconds)), "per_check": int(round(self.per_check)),
                "total": int(round(self.total))}
