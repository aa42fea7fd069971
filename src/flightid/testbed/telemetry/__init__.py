"""MAVLink 2 telemetry to ground tools (QGroundControl, MAVProxy) and .tlog recording.

The simulation calls :meth:`MavlinkTelemetry.send_state` at every plant sub-step; the link
decimates by *simulated* time to the usual autopilot stream rates, answers a ground station's
parameter requests from a small read-only set, optionally paces the simulation to the wall
clock, and writes every message it sends to a .tlog that ``mavlogdump.py`` and MAVExplorer
read. Network trouble (no listener, refused port, any send error) never raises and never
slows the simulation: it is counted and returned once, in :class:`TelemetryStats`.
:class:`TelemetryObserver` connects a link to the closed loop.

Modules: :mod:`~.encoding` (messages from an aircraft state), :mod:`~.transport` (URL and
UDP socket), :mod:`~.tlog`, :mod:`~.pacing` (stream schedule and realtime pace),
:mod:`~.parameters` (the read-only parameter set), :mod:`~.link`, :mod:`~.stats` (its report)
and :mod:`~.observer`.

pymavlink is an optional dependency (``pip install 'flightid[mavlink]'``), imported only when
a link is opened.

Watch a run with ``mavproxy.py --master=udpin:127.0.0.1:14550`` or QGroundControl, which
listens on UDP 14550 by default.
"""

from flightid.testbed.telemetry.link import MavlinkTelemetry
from flightid.testbed.telemetry.observer import TelemetryObserver
from flightid.testbed.telemetry.pacing import STREAM_RATES_HZ
from flightid.testbed.telemetry.stats import TelemetryStats
from flightid.testbed.telemetry.transport import DEFAULT_URL

__all__ = ["DEFAULT_URL", "STREAM_RATES_HZ", "MavlinkTelemetry", "TelemetryObserver", "TelemetryStats"]
