"""Stopping cleanly on Ctrl-C and SIGTERM.

While :func:`handled` is active, SIGINT and SIGTERM only set a flag; the closed loop checks it at
every sample and campaigns and studies between runs, so a run ends at a sample boundary with its
folder complete (``end_reason: "interrupted"``) instead of wherever the signal happened to land
(inside a compiled kernel, a KeyboardInterrupt became a ``SystemError``). A second signal stops
at once. Outside :func:`handled` (a library user's own program) nothing changes.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator

__all__ = ["exit_status", "handled", "ignore_in_worker", "requested"]

_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_received: list[int] = []


def requested() -> bool:
    """Whether a stop was asked for (a signal arrived while :func:`handled` was active)."""
    return bool(_received)


def exit_status() -> int:
    """The conventional exit status of the first signal received: 130 for SIGINT, 143 for SIGTERM."""
    return 128 + _received[0] if _received else 0


def _on_signal(signum, frame) -> None:
    if _received:                       # the second one: stop now
        signal.signal(signal.SIGINT, signal.default_int_handler)
        raise KeyboardInterrupt
    _received.append(signum)


@contextlib.contextmanager
def handled() -> Iterator[None]:
    """Turn SIGINT and SIGTERM into a stop request for the duration of the block."""
    _received.clear()
    previous = {number: signal.signal(number, _on_signal) for number in _SIGNALS}
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)


def ignore_in_worker() -> None:
    """For a pool's worker processes: the parent decides when to stop, the workers finish their task."""
    for number in _SIGNALS:
        signal.signal(number, signal.SIG_IGN)
