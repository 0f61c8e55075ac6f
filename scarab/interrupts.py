"""Ctrl-C (SIGINT) and SIGTERM as a clean stop: a run ends at a whole step and keeps it.

`deferred()` holds both signals while a time loop runs: the handler only raises a flag,
which the loop reads once a step, so the state is never caught half way through a step.
The run then stops, keeps what it computed up to that step and raises `Interrupted`,
which carries those partial results. `Interrupted` is a KeyboardInterrupt: the handlers
of ordinary errors (a failed run of one code, say) let it through, and so does a pool of
worker processes, to the command line, which reports it in one line with exit code 130.
"""

import signal
import threading
from contextlib import contextmanager

EXIT_CODE = 130  # 128 + SIGINT, as shells report an interrupted program


class Interrupted(KeyboardInterrupt):
    """A run stopped by SIGINT or SIGTERM; `partial` holds its results up to the step it
    stopped at (a RunResult, or None), `step` that step."""

    def __init__(self, message, partial=None, step=None):
        super().__init__(message)
        self.partial, self.step = partial, step

    def __str__(self):
        return self.args[0] if self.args else "interrupted"


class _Flag:
    requested = False
    signal_name = None


@contextmanager
def deferred():
    """A flag (`.requested`) raised by SIGINT or SIGTERM while the block runs, instead of an
    exception at an arbitrary point; outside the main thread (a dask worker) signals cannot
    be caught, and the flag stays down."""
    flag = _Flag()
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return

    def hold(number, frame):
        flag.requested, flag.signal_name = True, signal.Signals(number).name

    previous = {number: signal.signal(number, hold) for number in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield flag
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)


def terminate_as_interrupt():
    """Make SIGTERM raise KeyboardInterrupt as SIGINT does (for the command line's process)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, signal.default_int_handler)
