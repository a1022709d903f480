"""Named points of a run where a test can stop it, to kill it exactly there.

A kill test cannot place a SIGKILL by a clock: on a loaded machine the run may be far past the
moment the test meant. Instead the test starts the run with ``ELSYNC_STOP_AT=<point>``; on
reaching that point the run prints ``elsync: stopped at <point>`` on stderr and stops itself
(SIGSTOP), and the test kills the stopped process group. Without the variable a checkpoint does
nothing. The points: ``stage:<name>`` at every progress stage of ``elsync derive``
(``stage:dynamics`` ... ``stage:publish``), ``selftest:compiled``, ``selftest:examples``,
``selftest:golden``, ``publish:aside`` (the old tree renamed aside, the new one not yet in) and
``publish:swapped`` (the new tree in, the old one not yet deleted) -- the last two also in
``simulate``'s publisher (:mod:`runtime.publish`), with ``simulate:tmp-created`` and
``simulate:figures`` before them; ``campaign:stored`` after each part of a campaign's rows is
stored (its lock held).
"""

from __future__ import annotations

import os
import signal
import sys

VARIABLE = "ELSYNC_STOP_AT"


_FIRED: set[str] = set()  # points this process stopped at already (each stops it once)


def reached(point: str) -> None:
    """Stop here the first time this process reaches ``point`` when :data:`VARIABLE` names it
    (see the module docstring); a test that continues the process (SIGCONT) is not stopped
    there again."""
    if os.environ.get(VARIABLE) != point or not hasattr(signal, "SIGSTOP") or point in _FIRED:
        return
    _FIRED.add(point)
    print(f"elsync: stopped at {point}", file=sys.stderr, flush=True)
    os.kill(os.getpid(), signal.SIGSTOP)
