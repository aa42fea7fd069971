"""flightid's own JSBSim systems, added to every aircraft it loads: the hold of the axis not flown
(altitude and Mach for a lateral flight, wings level for a longitudinal one) and the running sums
of the surface deflections. Each runs inside JSBSim, so that its 120 Hz frames need no Python in
between; a flight sets their gains and references as properties and engages them.
"""

from __future__ import annotations

from flightid.axes import LATERAL, METRES_PER_FOOT

#: The altitude and Mach hold of :class:`flightid.aircraft.flight.LongitudinalHold`, as a JSBSim
#: system: a channel run every ``execrate`` frames while ``flightid/hold/engaged`` is 1, so that
#: JSBSim steps without a Python call in between. Its gains and references are properties, set
#: from Python after the trim. Elevator (normalised, positive nose-down) and throttle::
#:
#:     de = trim - (k_h e_h + k_i int e_h - k_hdot hdot + k_bank (1/max(cos phi, 0.3) - 1) - k_q q)
#:     dt = trim + k_M e_M + k_Mi int e_M
#:
#: Against the Python hold it replaces: JSBSim's integrator is trapezoidal (the first step adds
#: half of e dt), the channel runs on the fourth frame of each four, and it reads the Mach number
#: of the previous frame (JSBSim computes Mach after the systems). 20 s of the paper's aileron
#: square wave differ by at most 0.013 m of altitude and 5e-6 of Mach. The throttle goes to every
#: engine (:func:`longitudinal_hold_system`).
HOLD_SYSTEM = """
<system name="flightid-longitudinal-hold">
  <property value="0">flightid/hold/engaged</property>
  <property value="0">flightid/hold/altitude-m</property>
  <property value="0">flightid/hold/mach</property>
  <property value="0">flightid/hold/elevator-trim-norm</property>
  <property value="0">flightid/hold/throttle-trim-norm</property>
  <property value="0">flightid/hold/k-altitude</property>
  <property value="0">flightid/hold/k-integral</property>
  <property value="0">flightid/hold/k-climb</property>
  <property value="0">flightid/hold/k-bank</property>
  <property value="0">flightid/hold/k-pitch-rate</property>
  <property value="0">flightid/hold/k-mach</property>
  <property value="0">flightid/hold/k-mach-integral</property>
  <channel name="flightid-hold" execute="flightid/hold/engaged" execrate="{execrate}">
    <fcs_function name="flightid/hold/altitude-error-m">
      <function><difference>
        <property>flightid/hold/altitude-m</property><property>position/h-sl-meters</property>
      </difference></function>
    </fcs_function>
    <integrator name="flightid/hold/altitude-error-integral">
      <input>flightid/hold/altitude-error-m</input><c1>1</c1>
    </integrator>
    <fcs_function name="flightid/hold/elevator-cmd-norm">
      <function><difference>
        <property>flightid/hold/elevator-trim-norm</property>
        <sum>
          <product><property>flightid/hold/k-altitude</property><property>flightid/hold/altitude-error-m</property></product>
          <product><property>flightid/hold/k-integral</property><property>flightid/hold/altitude-error-integral</property></product>
          <product><value>-{metres_per_foot}</value><property>flightid/hold/k-climb</property><property>velocities/h-dot-fps</property></product>
          <product><property>flightid/hold/k-bank</property><difference>
            <quotient><value>1</value><max><cos><property>attitude/phi-rad</property></cos><value>0.3</value></max></quotient>
            <value>1</value>
          </difference></product>
          <product><value>-1</value><property>flightid/hold/k-pitch-rate</property><property>velocities/q-rad_sec</property></product>
        </sum>
      </difference></function>
      <clipto><min>-1</min><max>1</max></clipto>
      <output>fcs/elevator-cmd-norm</output>
    </fcs_function>
    <fcs_function name="flightid/hold/mach-error">
      <function><difference><property>flightid/hold/mach</property><property>velocities/mach</property></difference></function>
    </fcs_function>
    <integrator name="flightid/hold/mach-error-integral">
      <input>flightid/hold/mach-error</input><c1>1</c1>
    </integrator>
    <fcs_function name="flightid/hold/throttle-cmd-norm">
      <function><sum>
        <property>flightid/hold/throttle-trim-norm</property>
        <product><property>flightid/hold/k-mach</property><property>flightid/hold/mach-error</property></product>
        <product><property>flightid/hold/k-mach-integral</property><property>flightid/hold/mach-error-integral</property></product>
      </sum></function>
      <clipto><min>0</min><max>1</max></clipto>
      {throttle_outputs}
    </fcs_function>
  </channel>
</system>
"""


def throttle_outputs(engines: int) -> str:
    """The ``<output>`` elements of a throttle command that drives each of ``engines`` engines alike
    (``fcs/throttle-cmd-norm`` alone is the first engine's: on a twin, the other would stay at trim
    and the difference yaw the aircraft)."""
    return "".join(f"<output>fcs/throttle-cmd-norm[{i}]</output>" for i in range(engines))


def longitudinal_hold_system(*, execrate: int, engines: int) -> str:
    """:data:`HOLD_SYSTEM` run every ``execrate`` frames, its throttle on each of ``engines`` engines."""
    return HOLD_SYSTEM.format(execrate=execrate, metres_per_foot=METRES_PER_FOOT,
                              throttle_outputs=throttle_outputs(engines))


def lateral_hold_system(*, execrate: int, commands: tuple[str, ...]) -> str:
    """The wings-level hold of a longitudinal flight, as a JSBSim system: while
    ``flightid/lateral-hold/engaged`` is 1, every ``execrate`` frames, each lateral command is its
    trim value less a state feedback on the lateral state's perturbation from trim::

        u_i = trim_i - sum_j k_ij (x_j - x_trim_j),   x = (p, r, beta, phi)

    The gains (normalised command per rad/s or rad) and references are properties, set from Python
    (:class:`flightid.aircraft.flight.LateralHold`)."""
    base = "flightid/lateral-hold"
    names = [f"{base}/engaged"] + [f"{base}/reference-{j}" for j in range(len(LATERAL.states))]
    functions = []
    for i, command in enumerate(commands):
        names.append(f"{base}/trim-{i}-norm")
        terms = ""
        for j, (prop, _) in enumerate(LATERAL.state_properties):
            names.append(f"{base}/k-{i}-{j}")
            terms += (f"<product><property>{base}/k-{i}-{j}</property><difference><property>{prop}</property>"
                      f"<property>{base}/reference-{j}</property></difference></product>")
        functions.append(f'<fcs_function name="{base}/command-{i}-norm"><function><difference>'
                         f"<property>{base}/trim-{i}-norm</property><sum>{terms}</sum></difference></function>"
                         f"<clipto><min>-1</min><max>1</max></clipto><output>{command}</output></fcs_function>")
    properties = "".join(f'<property value="0">{name}</property>' for name in names)
    return (f'<system name="flightid-lateral-hold">{properties}<channel name="flightid-lateral-hold" '
            f'execute="{base}/engaged" execrate="{execrate}">{"".join(functions)}</channel></system>')


def speed_hold_system(*, execrate: int, engines: int) -> str:
    """The energy hold of a longitudinal flight, as a JSBSim system: while
    ``flightid/speed-hold/engaged`` is 1, every ``execrate`` frames, every engine's throttle is its
    trim value plus a proportional and integral term on the error of the energy height (m), the
    altitude's error plus the airspeed's as the height it is worth at trim::

        throttle = trim + k_E e_E + k_Ei int e_E,   e_E = (h_trim - h) + (V_trim / g) (V_trim - V)

    Slow by design (:class:`flightid.aircraft.flight.LateralHold`): it replaces the energy the
    manoeuvres' drag takes, which the elevator would otherwise take from the altitude, and leaves
    the fast motion to the model."""
    base = "flightid/speed-hold"
    names = ["engaged", "altitude-m", "airspeed-m-s", "height-per-speed-s", "throttle-trim-norm", "k-energy",
             "k-integral"]
    properties = "".join(f'<property value="0">{base}/{name}</property>' for name in names)
    return (f'<system name="flightid-speed-hold">{properties}'
            f'<channel name="flightid-speed-hold" execute="{base}/engaged" execrate="{execrate}">'
            f'<fcs_function name="{base}/error-m"><function><sum>'
            f"<difference><property>{base}/altitude-m</property><property>position/h-sl-meters</property></difference>"
            f"<product><property>{base}/height-per-speed-s</property><difference>"
            f"<property>{base}/airspeed-m-s</property>"
            f"<product><value>{METRES_PER_FOOT!r}</value><property>velocities/vt-fps</property></product>"
            f"</difference></product></sum></function></fcs_function>"
            f'<integrator name="{base}/error-integral"><input>{base}/error-m</input><c1>1</c1></integrator>'
            f'<fcs_function name="{base}/throttle-cmd-norm"><function><sum>'
            f"<property>{base}/throttle-trim-norm</property>"
            f"<product><property>{base}/k-energy</property><property>{base}/error-m</property></product>"
            f"<product><property>{base}/k-integral</property><property>{base}/error-integral</property></product>"
            f"</sum></function><clipto><min>0</min><max>1</max></clipto>{throttle_outputs(engines)}</fcs_function>"
            "</channel></system>")


#: The running sum of each surface's deflection over JSBSim frames, one property per surface: a
#: channel at the end of the flight control system adds the frame's deflection (after the
#: actuators) to it, so that a flight reads the mean deflection over a sample from two values
#: instead of one property read per frame.
SURFACE_SUM = "flightid/surfaces/sum-{index}-rad"


def surface_sums_channel(positions: tuple[str, ...]) -> str:
    """The channel of :data:`SURFACE_SUM` summers (each adds its own last value and the deflection)."""
    summers = "".join(f'<summer name="{SURFACE_SUM.format(index=i)}"><input>{SURFACE_SUM.format(index=i)}</input>'
                      f"<input>{position}</input></summer>" for i, position in enumerate(positions))
    return f'<channel name="flightid-surface-sums">{summers}</channel>'
