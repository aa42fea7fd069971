"""Loading the JSBSim F-16 shipped with the ``jsbsim`` wheel, in two airframe variants.

``bare`` (the default) is the airframe the paper identifies: aileron and rudder surfaces follow
the pilot's commands directly. The shipped ``f16.xml`` routes a roll-rate PID into the aileron
and a yaw-rate/lateral-load PID into the rudder; the bare variant is built at run time, from the
installed file, in a temporary JSBSim root with those two loops removed. ``augmented`` is the
aircraft as shipped. No JSBSim file is copied into this repository.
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
from functools import lru_cache
from pathlib import Path

import jsbsim

from flightid.errors import InputError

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
    """

    name: str
    aileron_limit_rad: float
    rudder_limit_rad: float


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


@lru_cache(maxsize=None)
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


@lru_cache(maxsize=None)
def _bare_root(aircraft: str) -> str:
    """A JSBSim root whose ``aircraft`` has its lateral stability loops removed.

    The engines, systems and the aircraft's own ``Systems`` folder are symbolic links into
    the installed package; only the edited aircraft file is written. Kept for the process's
    life (one per aircraft) and removed at exit.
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
    tree.write(root / "aircraft" / aircraft / f"{aircraft}.xml")
    return str(root)


def load_aircraft(aircraft: str = "f16", airframe: str = "bare") -> jsbsim.FGFDMExec:
    """A fresh ``FGFDMExec`` with ``aircraft`` loaded in the given airframe variant."""
    _check_aircraft(aircraft, airframe)
    root = _bare_root(aircraft) if airframe == "bare" else None
    with quiet_stdout():
        fdm = jsbsim.FGFDMExec(root)
        fdm.set_debug_level(0)
        if not fdm.load_model(aircraft):
            raise InputError(f"JSBSim could not load aircraft {aircraft!r}")
    return fdm
