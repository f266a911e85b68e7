"""Interrupts that Python would lose, in every process of the code location.

Dagster turns SIGINT and SIGTERM into an exception raised wherever the step's process
is. When that is inside a callback Python calls on its own (a garbage-collection
callback, or a ctypes callback: numba's compiler calls back into Python while it caches
what it compiled), the exception cannot propagate: Python prints "Exception ignored ..."
with a traceback on stderr and the step goes on as if nothing came. Installed once (at the
import of the code location, so in the step processes too), the interrupt is sent again
a moment later instead, from a thread, where it lands in ordinary code."""

from __future__ import annotations

import os
import signal
import sys
import threading


def redeliver_lost_interrupts() -> None:
    """Chain a ``sys.unraisablehook`` that re-sends SIGINT for a lost interrupt (once per process)."""
    import dagster as dg

    previous = sys.unraisablehook
    if getattr(previous, "redelivers", False):
        return
    lost = (KeyboardInterrupt, dg.DagsterExecutionInterruptedError)

    def hook(unraisable) -> None:
        if isinstance(unraisable.exc_value, lost):
            # later and from a thread: a handler that ran inside this hook would be lost too
            threading.Timer(0.05, os.kill, (os.getpid(), signal.SIGINT)).start()
            return
        previous(unraisable)

    hook.redelivers = True  # type: ignore[attr-defined]
    sys.unraisablehook = hook
