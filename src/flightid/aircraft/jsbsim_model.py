"""Loading the JSBSim F-16 shipped with the ``jsbsim`` wheel, in two airframe variants.

``bare`` (the default) is the airframe the paper identifies: aileron and rudder surfaces follow
the pilot's commands directly. The shipped ``f16.xml`` routes a roll-rate PID into the aileron
and a yaw-rate/lateral-load PID into the rudder; the bare variant is built at run time, from the
installed file, in a temporary JSBSim root with those two loops removed. ``augmented`` is the
aircraft as shipped. Both carry flightid's longitudinal hold as a JSBSim system
(:data:`HOLD_SYSTEM`), idle until a flight engages it. No JSBSim file is copied into this
repository.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import shutil
import sys
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import jsbsim

from flightid.errors import InputError

METRES_PER_FOOT = 0.3048

AIRFRAMES = ("bare", "augmented")

#: Which summer of the shipped flight control system each stability loop enters, and the
#: loop (a PID component) removed from it and from the channel in the bare airframe. The yaw
#: loop's PID also writes ``fcs/rudder-pos-norm`` itself, which washes a held rudder out within
#: a few frames: removing only its summer input is not enough.
_F16_AUGMENTATION_LOOPS = (
    ("fcs/roll-rate-command", "fcs/roll-rate-pid"),
    ("fcs/yaw-scheduler", "fcs/yaw-load-pid"),
)


@dataclass(frozen=True)
class AircraftSpec:
    """What flightid needs to know of an aircraft beyond its JSBSim file.

    Attributes
    ----------
    name : str
        JSBSim model name.
    aileron_limit_rad, rudder_limit_rad : float
        Surface travel: deflection (rad) at normalised command 1, read from the aircraft file.
    surface_positions : tuple of str
        The properties holding each surface's deflection as the aerodynamics use it (rad), in
        the order of the inputs: after the actuator (the F-16's rudder is rate limited).
    """

    name: str
    aileron_limit_rad: float
    rudder_limit_rad: float
    surface_positions: tuple[str, ...] = ("fcs/aileron-pos-rad", "fcs/rudder-pos-rad")


SUPPORTED_AIRCRAFT = ("f16",)


@contextlib.contextmanager
def quiet_stdout():
    """Silence JSBSim's C++ banner and trim chatter, which write straight to file descriptor 1."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def _check_aircraft(aircraft: str, airframe: str) -> None:
    if aircraft not in SUPPORTED_AIRCRAFT:
        raise InputError(f"unknown aircraft {aircraft!r}; expected one of: {', '.join(SUPPORTED_AIRCRAFT)}")
    if airframe not in AIRFRAMES:
        raise InputError(f"unknown airframe variant {airframe!r}; expected one of: {', '.join(AIRFRAMES)}")


def _surface_range(fcs: ET.Element, component: str) -> float:
    for element in fcs.iter("aerosurface_scale"):
        if element.get("name") == component:
            return float(element.find("range/max").text)
    raise InputError(f"aircraft file has no aerosurface_scale {component!r}")


@cache
def aircraft_spec(aircraft: str = "f16") -> AircraftSpec:
    """Surface ranges of ``aircraft``, read from the installed JSBSim file."""
    _check_aircraft(aircraft, "bare")
    path = Path(jsbsim.get_default_root_dir()) / "aircraft" / aircraft / f"{aircraft}.xml"
    fcs = ET.parse(path).getroot().find("flight_control")
    return AircraftSpec(
        name=aircraft,
        aileron_limit_rad=_surface_range(fcs, "fcs/aileron-control"),
        rudder_limit_rad=_surface_range(fcs, "fcs/rudder-control"),
    )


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
#: square wave differ by at most 0.013 m of altitude and 5e-6 of Mach.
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
      <output>fcs/throttle-cmd-norm</output>
    </fcs_function>
  </channel>
</system>
"""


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


@cache
def _flightid_root(aircraft: str, airframe: str, hold_every_steps: int) -> str:
    """A JSBSim root whose ``aircraft`` carries flightid's hold system and, for the bare
    airframe, has its lateral stability loops removed.

    The engines, systems and the aircraft's own ``Systems`` folder are symbolic links into
    the installed package; only the edited aircraft file is written. Kept for the process's
    life (one per variant) and removed at exit.
    """
    source = Path(jsbsim.get_default_root_dir())
    root = Path(tempfile.mkdtemp(prefix="flightid-jsbsim-"))
    atexit.register(shutil.rmtree, root, ignore_errors=True)
    (root / "aircraft" / aircraft).mkdir(parents=True)
    for folder in ("engine", "systems"):
        os.symlink(source / folder, root / folder)
    for entry in (source / "aircraft" / aircraft).iterdir():
        if entry.name != f"{aircraft}.xml":
            os.symlink(entry, root / "aircraft" / aircraft / entry.name)
    tree = ET.parse(source / "aircraft" / aircraft / f"{aircraft}.xml")
    fcs = tree.getroot().find("flight_control")
    if airframe == "bare":
        for component, loop in _F16_AUGMENTATION_LOOPS:
            summer = next(e for e in fcs.iter() if e.get("name") == component)
            removed = [i for i in summer.findall("input") if i.text.strip() == loop]
            if not removed:
                raise InputError(f"{aircraft}.xml: {component} has no input {loop}; cannot build the bare airframe")
            for element in removed:
                summer.remove(element)
            for channel in fcs.iter("channel"):
                for pid in channel.findall("pid"):
                    if pid.get("name") == loop:
                        channel.remove(pid)
    # Last in the flight control, so that each frame adds the deflection it flies with.
    fcs.append(ET.fromstring(surface_sums_channel(aircraft_spec(aircraft).surface_positions)))
    # (JSBSim runs systems before the flight control, wherever they stand in the file.)
    tree.getroot().append(ET.fromstring(HOLD_SYSTEM.format(execrate=hold_every_steps, metres_per_foot=METRES_PER_FOOT)))
    tree.write(root / "aircraft" / aircraft / f"{aircraft}.xml")
    return str(root)


def load_aircraft(aircraft: str = "f16", airframe: str = "bare", *, hold_every_steps: int = 4) -> jsbsim.FGFDMExec:
    """A fresh ``FGFDMExec`` with ``aircraft`` loaded in the given airframe variant, its hold
    system (:data:`HOLD_SYSTEM`, disengaged) run every ``hold_every_steps`` frames once engaged."""
    _check_aircraft(aircraft, airframe)
    root = _flightid_root(aircraft, airframe, int(hold_every_steps))
    with quiet_stdout():
        fdm = jsbsim.FGFDMExec(root)
        fdm.set_debug_level(0)
        if not fdm.load_model(aircraft):
            raise InputError(f"JSBSim could not load aircraft {aircraft!r}")
    return fdm
