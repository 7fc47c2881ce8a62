"""Ctrl-C and SIGTERM as a stop request that cannot be lost.

Python delivers a signal's ``KeyboardInterrupt`` wherever the main thread happens to be. When
that is inside a ctypes callback (numba's compiler calls one while it compiles or caches code),
the interpreter prints "Exception ignored" and carries on, so a run told to stop would finish
and exit 0. :class:`SignalStop` records the request as well: the loops that poll it
(``should_stop``) stop at their next message even when the exception was swallowed. No ROS
import.
"""

from __future__ import annotations

import signal
import threading

__all__ = ["SignalStop"]

#: the signals a long command stops on
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class SignalStop:
    """SIGINT and SIGTERM recorded as a stop request while installed (main thread only).

    Calling the object tells whether a stop was asked (use it as a ``should_stop``). With
    ``interrupt`` true the handler also raises KeyboardInterrupt at once, so blocking calls end
    too; with it false the request is only recorded, for loops that end between messages. Off
    the main thread no handler can be installed and the object stays false. Use it as a context
    manager, or :meth:`install` and :meth:`restore`.
    """

    def __init__(self, *, interrupt: bool = True):
        self.interrupt = bool(interrupt)
        self.signum: int | None = None
        self._event = threading.Event()
        self._previous: dict = {}

    def __call__(self) -> bool:
        return self._event.is_set()

    def _handle(self, signum, frame):
        if self.signum is None:  # the first signal is the one reported
            self.signum = signum
        self._event.set()
        if self.interrupt:
            raise KeyboardInterrupt

    def install(self) -> "SignalStop":
        if threading.current_thread() is threading.main_thread() and not self._previous:
            for sig in STOP_SIGNALS:
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def restore(self) -> None:
        previous, self._previous = self._previous, {}
        for sig, handler in previous.items():
            signal.signal(sig, handler)

    def __enter__(self) -> "SignalStop":
        return self.install()

    def __exit__(self, *exc) -> None:
        self.restore()
