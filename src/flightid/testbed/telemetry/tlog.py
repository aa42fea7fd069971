"""The .tlog recording that ``mavlogdump.py`` and MAVExplorer read.

Each message is written after an 8-byte big-endian timestamp in microseconds since the Unix
epoch: the wall-clock time at which the log was opened plus the message's *simulated* time, so
the log's time axis is simulated time whatever the realtime factor.
"""

from __future__ import annotations

import contextlib
import struct
import time
from pathlib import Path

from flightid.errors import InputError
from flightid.testbed.telemetry.encoding import finite_int
from flightid.testbed.telemetry.transport import SendErrors

TLOG_FLUSH_BYTES = 16384


class TlogWriter:
    """Buffers stamped messages and writes them whole, so an interrupted run leaves a readable log.

    The buffer is written when a HEARTBEAT has been added (at the caller's next
    :meth:`flush_if_due`), when it holds 16 KiB, and at every :meth:`flush`. A write failure
    is counted in `errors` and closes the log; it never raises.

    Parameters
    ----------
    path : Path or None
        The .tlog to create (or overwrite); None records nothing.
    errors : SendErrors
        Where write failures are counted.

    Raises
    ------
    InputError
        The file cannot be created.
    """

    def __init__(self, path: Path | None, *, errors: SendErrors) -> None:
        self.path = path
        self._errors = errors
        self._file = None
        if path is not None:
            try:
                self._file = open(path, "wb", buffering=0)  # noqa: SIM115 - closed by close()
            except OSError as error:
                raise InputError(f"cannot create tlog {str(path)!r}: {error}") from None
        self._epoch_us = int(time.time() * 1e6)
        self._buffer = bytearray()
        self._flush_pending = False

    def append(self, datagram: bytes, *, kind: str, time_s: float) -> None:
        """Buffer the message `datagram` of type `kind`, stamped at simulated time `time_s`."""
        if self._file is None:
            return
        # mavutil's tlog reader takes the low two bits of the timestamp as a link id.
        offset_us = finite_int(time_s, scale=1e6, low=0, high=2**62, missing=0)
        stamp_us = (self._epoch_us + offset_us) & ~3
        self._buffer += struct.pack(">Q", stamp_us)
        self._buffer += datagram
        if kind == "HEARTBEAT":
            self._flush_pending = True

    def flush_if_due(self) -> None:
        """Write the buffer if a HEARTBEAT was added since the last write or it holds 16 KiB."""
        if self._flush_pending or len(self._buffer) >= TLOG_FLUSH_BYTES:
            self.flush()

    def flush(self) -> None:
        """Write the buffered messages."""
        self._flush_pending = False
        if self._file is None or not self._buffer:
            return
        try:
            self._file.write(bytes(self._buffer))
        except OSError as error:
            self._errors.record(error, f"writing tlog {self.path}; tlog closed")
            with contextlib.suppress(OSError):
                self._file.close()
            self._file = None
        self._buffer.clear()

    def close(self) -> None:
        """Flush and close the file."""
        self.flush()
        if self._file is not None:
            try:
                self._file.close()
            except OSError as error:
                self._errors.record(error, "closing the tlog")
            self._file = None
