"""What a telemetry link did, for the end-of-run report: a line for logs and a table for people."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class TelemetryStats:
    """What a link did, returned by :meth:`MavlinkTelemetry.close`.

    Parameters
    ----------
    messages_sent : dict of str to int
        Messages encoded, written to the tlog and handed to the socket, by type. A message
        whose datagram failed is counted here and in `send_errors`.
    messages_received : dict of str to int
        Messages decoded from the network, by type (``BAD_DATA`` for undecodable bytes),
        including the ignored ones.
    send_errors : int
        Failed socket operations (a refused port shows up as ``ConnectionRefusedError``
        on a later send or receive) and tlog write failures.
    first_error : str or None
        The first of those errors, as one line.
    tlog_path : Path or None
        The .tlog written, if any.
    simulated_time_s : float
        Simulated time of the last sample sent.
    """

    messages_sent: dict[str, int]
    messages_received: dict[str, int]
    send_errors: int
    first_error: str | None
    tlog_path: Path | None
    simulated_time_s: float

    @property
    def total_sent(self) -> int:
        """Total number of messages sent."""
        return sum(self.messages_sent.values())

    def summary(self) -> str:
        """One line for the end-of-run report."""
        line = f"MAVLink: {self.total_sent} messages sent over {self.simulated_time_s:.1f} s"
        if self.messages_received:
            line += f", {sum(self.messages_received.values())} received"
        if self.tlog_path is not None:
            line += f", log {self.tlog_path}"
        if self.send_errors:
            line += f"; {self.send_errors} send errors, first: {self.first_error}"
        return line

    def table(self) -> str:
        """A small aligned text table for people: messages sent by type, received by type, errors, tlog."""
        counts = [("sent", self.total_sent), *((f"  {kind}", n) for kind, n in sorted(self.messages_sent.items()))]
        counts.append(("received", sum(self.messages_received.values())))
        counts += [(f"  {kind}", n) for kind, n in sorted(self.messages_received.items())]
        counts.append(("send errors", self.send_errors))
        texts = [("first error", self.first_error)] if self.first_error is not None else []
        texts.append(("tlog", "none" if self.tlog_path is None else str(self.tlog_path)))
        label_width = max(len(label) for label, _ in [*counts, *texts])
        count_width = max(len(str(n)) for _, n in counts)
        lines = [f"MAVLink telemetry over {self.simulated_time_s:.1f} s of simulated time"]
        lines += [f"  {label:<{label_width}}  {n:>{count_width}}" for label, n in counts]
        lines += [f"  {label:<{label_width}}  {text}" for label, text in texts]
        return "\n".join(lines)
