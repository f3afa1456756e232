"""Signals during long commands: SIGTERM ends a search or a run as cleanly as Ctrl-C."""

from __future__ import annotations

import signal
import sys
from contextlib import contextmanager
from typing import Callable, Iterator


@contextmanager
def interruptible() -> Iterator[Callable[[], None]]:
    """Treat SIGTERM like Ctrl-C, so that a terminated command ends as cleanly as an interrupted one.

    Yields a check to call between units of work. Python drops an exception raised while
    it runs a finalizer or a weakref callback (and prints it as "Exception ignored"), so the
    handler also records the signal, such a dropped interrupt is not printed, and the check
    raises KeyboardInterrupt again.
    """
    received: list[int] = []

    def raise_interrupt(signum, frame):
        received.append(signum)
        raise KeyboardInterrupt

    def check() -> None:
        if received:
            raise KeyboardInterrupt

    def unraisable(args) -> None:
        if not (received and issubclass(args.exc_type, KeyboardInterrupt)):
            previous_hook(args)

    previous = {sig: signal.signal(sig, raise_interrupt) for sig in (signal.SIGINT, signal.SIGTERM)}
    previous_hook, sys.unraisablehook = sys.unraisablehook, unraisable
    try:
        yield check
    finally:
        sys.unraisablehook = previous_hook
        for sig, handler in previous.items():
            signal.signal(sig, handler)
