"""Progress of long offline runs on a terminal (tqdm), silent everywhere else.

One helper for every command that reads a long input: :func:`progress` returns a bar that is
drawn on standard error only when standard error is a terminal and the caller is not quiet, so
pipes, log files, CI and tests see nothing. No ROS import.
"""

from __future__ import annotations

import os
import sys

__all__ = ["progress", "Progress"]


class Progress:
    """A counter with ``update(n)`` and ``close()``; draws a tqdm bar when enabled."""

    def __init__(self, total=None, *, desc: str = "", unit: str = "sample", enabled: bool = True, stream=None):
        if total is not None and (isinstance(total, bool) or not isinstance(total, int) or total < 0):
            raise ValueError(f"total must be a non-negative integer or None, got {total!r}")
        self.total = total
        self.count = 0
        self._bar = None
        if enabled:
            from tqdm import tqdm  # noqa: PLC0415 - only when a bar is drawn

            stream = stream or sys.stderr
            try:
                cols, lines = os.get_terminal_size(stream.fileno())
            except (OSError, ValueError, AttributeError):
                cols, lines = 0, 0
            # a terminal that reports no size (some consoles and ptys) gets 80 x 24: tqdm would draw
            # nothing in 0 columns and hide its bar below a screen of 0 lines
            size = {"dynamic_ncols": True} if cols > 0 else {"ncols": 80}
            if lines <= 0:
                size["nrows"] = 24
            self._bar = tqdm(total=total, desc=desc, unit=unit, unit_scale=True, file=stream, leave=False,
                             mininterval=0.5, **size)

    @property
    def drawn(self) -> bool:
        """True when a bar is drawn."""
        return self._bar is not None

    def update(self, n: int = 1):
        self.count += int(n)
        if self._bar is not None:
            self._bar.update(int(n))

    def at(self, done: int, total=None):
        """Move to ``done`` (of ``total``, when given): for callers that report absolute counts."""
        if total is not None and total != self.total:
            self.total = int(total)
            if self._bar is not None:
                self._bar.total = self.total
                self._bar.refresh()
        self.update(int(done) - self.count)

    def close(self):
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def progress(total=None, *, desc: str = "", unit: str = "sample", quiet: bool = False, stream=None) -> Progress:
    """A :class:`Progress` drawn on ``stream`` (default standard error) if it is a terminal and not ``quiet``."""
    stream = sys.stderr if stream is None else stream
    try:
        tty = bool(stream.isatty())
    except (AttributeError, ValueError):  # closed or not a real stream
        tty = False
    return Progress(total, desc=desc, unit=unit, enabled=tty and not quiet, stream=stream)
