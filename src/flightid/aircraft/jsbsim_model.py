"""Loading a JSBSim aircraft shipped with the ``jsbsim`` wheel, in two airframe variants.

``bare`` (the default) is the airframe the paper identifies: aileron and rudder surfaces follow
the pilot's commands directly. The shipped ``f16.xml`` routes a roll-rate PID into the aileron
and a yaw-rate/lateral-load PID into the rudder; the bare variant is built at run time, from the
installed file, in a temporary JSBSim root with those two loops removed. Another model's
bare variant has the scale of each surface its aerodynamics read fed the command itself (yaw
dampers, trim and limiters on the way bypassed). ``augmented`` is the aircraft as shipped.
Both carry flightid's holds as JSBSim systems (:mod:`flightid.aircraft.systems`), idle until a
flight engages them. No JSBSim file is copied into this repository.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import re
import shutil
import sys
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import jsbsim

from flightid.aircraft.catalogue import check_aircraft_name
from flightid.aircraft.systems import (
    lateral_hold_system,
    longitudinal_hold_system,
    speed_hold_system,
    surface_sums_channel,
)
from flightid.axes import axis_named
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
    """What flightid needs to know of an aircraft beyond its JSBSim file, for one axis's inputs.

    Attributes
    ----------
    name : str
        JSBSim model name.
    limits_rad : tuple of float
        Each input's travel: the deflection (rad) the controller may ask of each surface either way
        (the smaller side's, where a surface moves further one way than the other).
    surface_positions : tuple of str
        The properties holding each surface's deflection as the aerodynamics use it (rad), in the
        order of the inputs: after the actuator (the F-16's rudder is rate limited).
    command_scales_rad : tuple of (float, float)
        Each input's deflection (rad) at normalised command -1 (as a magnitude) and +1: a command
        in radians is divided by the side's scale.
    commands : tuple of str
        Each input's normalised command property.
    axis : str
        The axis whose inputs these are.
    """

    name: str
    limits_rad: tuple[float, ...]
    surface_positions: tuple[str, ...] = ("fcs/aileron-pos-rad", "fcs/rudder-pos-rad")
    command_scales_rad: tuple[tuple[float, float], ...] = ()
    commands: tuple[str, ...] = ("fcs/aileron-cmd-norm", "fcs/rudder-cmd-norm")
    axis: str = "lateral"

    def __post_init__(self):
        if not self.command_scales_rad:
            object.__setattr__(self, "command_scales_rad", tuple((v, v) for v in self.limits_rad))

    def scales_at(self, commands) -> tuple[float, ...]:
        """Each surface's deflection per unit command (rad) about the normalised ``commands`` (a
        trim): its side's scale, the mean of the two at exactly zero."""
        return tuple(high if command > 0 else low if command < 0 else 0.5 * (low + high)
                     for command, (low, high) in zip(commands, self.command_scales_rad, strict=True))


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
    check_aircraft_name(aircraft)
    if airframe not in AIRFRAMES:
        raise InputError(f"unknown airframe variant {airframe!r}; expected one of: {', '.join(AIRFRAMES)}")


def _aircraft_file(aircraft: str) -> Path:
    return Path(jsbsim.get_default_root_dir()) / "aircraft" / aircraft / f"{aircraft}.xml"


def _surface_range(fcs: ET.Element, component: str) -> float:
    for element in fcs.iter("aerosurface_scale"):
        if element.get("name") == component:
            return float(element.find("range/max").text)
    raise InputError(f"aircraft file has no aerosurface_scale {component!r}")


def _system_files(aircraft: str, root: ET.Element) -> list[tuple[str, Path]]:
    """(name, path) of each system file the aircraft file names, where JSBSim finds it: the
    aircraft's own ``Systems`` folder first, then the package's ``systems``."""
    source = Path(jsbsim.get_default_root_dir())
    found = []
    for element in root.findall("system"):
        name = element.get("file")
        if not name:
            continue
        stem = name.removesuffix(".xml")
        for folder in (source / "aircraft" / aircraft / "Systems", source / "systems"):
            if (folder / f"{stem}.xml").is_file():
                found.append((f"{stem}.xml", folder / f"{stem}.xml"))
                break
    return found


def _documents(aircraft: str) -> list[tuple[str | None, ET.ElementTree]]:
    """The aircraft file (name None) and its system files (by file name), parsed."""
    main = ET.parse(_aircraft_file(aircraft))
    return [(None, main)] + [(name, ET.parse(path)) for name, path in _system_files(aircraft, main.getroot())]


def _aerodynamics_position(root: ET.Element, aircraft: str, surface: str, axis: str) -> str:
    """The deflection property (rad) of ``surface`` the aerodynamics read most often."""
    aerodynamics = root.find("aerodynamics")
    text = ET.tostring(aerodynamics, encoding="unicode") if aerodynamics is not None else ""
    found = re.findall(rf"fcs/[\w-]*{surface}[\w-]*", text)
    if not found:
        raise InputError(f"aircraft {aircraft!r}: its aerodynamics read no {surface} deflection "
                         f"(fcs/...{surface}...); it cannot fly on the {axis} axis")
    name = max(sorted(set(found)), key=found.count)
    if not name.endswith("-rad"):
        raise InputError(f"aircraft {aircraft!r}: its aerodynamics read the {surface} as {name}; expected a "
                         "deflection in radians (fcs/...-pos-rad)")
    return name


def _scale_of(documents, aircraft: str, position: str) -> tuple[str | None, ET.Element]:
    """(the document's name, the element) of the one component of the flight control or the system
    files that writes ``position``: an ``aerosurface_scale`` (a surface written twice, or by another
    kind of component, is refused)."""
    writers = [(name, element) for name, tree in documents for element in tree.getroot().iter()
               if any((output.text or "").strip() == position for output in element.findall("output"))]
    if len(writers) == 1 and writers[0][1].tag == "aerosurface_scale":
        return writers[0]
    found = ", ".join(f"{w.tag} {w.get('name')!r}" for _, w in writers) or "none"
    raise InputError(f"aircraft {aircraft!r}: {position} is written by {found}; flightid drives a surface "
                     "through the one aerosurface_scale that writes it")


def _command_scales(scale: ET.Element) -> tuple[float, float]:
    """Deflection at command -1 (magnitude) and +1 of an ``aerosurface_scale`` fed the command
    directly (zero centred: each side of its domain maps onto that side of its range)."""
    def bound(path, default):
        text = scale.findtext(path)
        return float(text) if text is not None else default

    gain = bound("gain", 1.0)
    low, high = bound("range/min", -1.0), bound("range/max", 1.0)
    domain_low, domain_high = bound("domain/min", -1.0), bound("domain/max", 1.0)
    return abs(gain * low / domain_low), abs(gain * high / domain_high)


@cache
def aircraft_spec(aircraft: str = "f16", airframe: str = "bare", axis: str = "lateral") -> AircraftSpec:
    """The inputs of ``aircraft`` on ``axis`` and their travel, read from the installed JSBSim file.

    Lateral: the F-16's are its two summed surfaces. Any other model's are the aileron and the
    rudder deflection its aerodynamics read (the left aileron's, for most), with each one's travel
    from the scale that writes it. A surface that moves further one way than the other (the
    c172p's aileron: 20 deg up, 15 deg down) keeps its two scales as shipped; its bare airframe's
    scale moves it the smaller travel either way, so that the deflection per unit command has no
    kink at zero for a trim or a linearisation to straddle.

    Longitudinal: the elevator deflection the aerodynamics read, in the same way.
    """
    _check_aircraft(aircraft, airframe)
    axis_named(axis)
    documents = _documents(aircraft)
    root = documents[0][1].getroot()
    if axis == "longitudinal":
        position = _aerodynamics_position(root, aircraft, "elevator", axis)
        scale = _command_scales(_scale_of(documents, aircraft, position)[1])
        _check_travel(aircraft, "elevator", scale)
        if airframe == "bare":
            scale = (min(scale), min(scale))
        return AircraftSpec(name=aircraft, limits_rad=(min(scale),), surface_positions=(position,),
                            command_scales_rad=(scale,), commands=("fcs/elevator-cmd-norm",), axis=axis)
    if aircraft == "f16":
        fcs = root.find("flight_control")
        return AircraftSpec(name=aircraft, limits_rad=(_surface_range(fcs, "fcs/aileron-control"),
                                                       _surface_range(fcs, "fcs/rudder-control")))
    positions = tuple(_aerodynamics_position(root, aircraft, surface, axis) for surface in ("aileron", "rudder"))
    scales = tuple(_command_scales(_scale_of(documents, aircraft, position)[1]) for position in positions)
    for surface, scale in zip(("aileron", "rudder"), scales, strict=True):
        _check_travel(aircraft, surface, scale)
    if airframe == "bare":
        scales = tuple((min(scale), min(scale)) for scale in scales)
    return AircraftSpec(name=aircraft, limits_rad=(min(scales[0]), min(scales[1])),
                        surface_positions=positions, command_scales_rad=scales)


def engine_count(aircraft: str) -> int:
    """How many engines the aircraft file declares (at least one)."""
    propulsion = ET.parse(_aircraft_file(aircraft)).getroot().find("propulsion")
    return max(1, len(propulsion.findall("engine")) if propulsion is not None else 0)


def _check_travel(aircraft: str, surface: str, scale: tuple[float, float]) -> None:
    low, high = scale
    if not (low > 0 and high > 0):
        raise InputError(f"aircraft {aircraft!r}: its {surface} scale moves {low:g} / {high:g} rad at full "
                         "command; expected travel either way")


def _remove_f16_loops(fcs: ET.Element) -> None:
    for component, loop in _F16_AUGMENTATION_LOOPS:
        summer = next(e for e in fcs.iter() if e.get("name") == component)
        removed = [i for i in summer.findall("input") if i.text.strip() == loop]
        if not removed:
            raise InputError(f"f16.xml: {component} has no input {loop}; cannot build the bare airframe")
        for element in removed:
            summer.remove(element)
        for channel in fcs.iter("channel"):
            for pid in channel.findall("pid"):
                if pid.get("name") == loop:
                    channel.remove(pid)


def _feed_scales_the_commands(documents, aircraft: str, spec: AircraftSpec) -> set[str | None]:
    """Make the scale of each surface of ``spec`` the aerodynamics read take the pilot's command
    itself: whatever the shipped flight control adds on the way (trim, dampers, limiters, mixers)
    is bypassed, so the surface follows the command as the F-16's bare airframe does. Each scale
    moves its surface the same travel either way (:func:`aircraft_spec`). The elevator's takes the
    pitch trim as well, which JSBSim's full trim moves to balance the pitching moment. Returns the
    names of the documents edited (None: the aircraft file)."""
    edited = set()
    for position, command, (travel, _) in zip(spec.surface_positions, spec.commands, spec.command_scales_rad,
                                              strict=True):
        document, scale = _scale_of(documents, aircraft, position)
        edited.add(document)
        for element in [*scale.findall("input"), *scale.findall("gain"), *scale.findall("range"),
                        *scale.findall("domain"), *scale.findall("zero_centered")]:
            scale.remove(element)
        feed = ET.Element("input")
        feed.text = command
        if command == "fcs/elevator-cmd-norm":
            feed.text = "flightid/elevator-cmd-with-trim-norm"
            parent = next(p for _, tree in documents for p in tree.getroot().iter() if scale in list(p))
            parent.insert(list(parent).index(scale), ET.fromstring(
                f'<summer name="{feed.text}"><input>{command}</input><input>fcs/pitch-trim-cmd-norm</input></summer>'))
        scale.insert(0, feed)
        scale.insert(1, ET.fromstring(f"<range><min>{-travel!r}</min><max>{travel!r}</max></range>"))
    return edited


@cache
def _flightid_root(aircraft: str, airframe: str, hold_every_steps: int, axis: str = "lateral") -> str:
    """A JSBSim root whose ``aircraft`` carries flightid's holds and, for the bare airframe, flies
    the surfaces of ``axis`` straight from the commands.

    The bare F-16 has its two stability loops removed (:data:`_F16_AUGMENTATION_LOOPS`); any
    other model has the scales of its aileron and rudder fed the commands directly, and on the
    longitudinal axis every model its elevator's too. The engines, systems and the aircraft's own
    folders are symbolic links into the installed package; only the edited files are written. Kept
    for the process's life (one per variant) and removed at exit.
    """
    source = Path(jsbsim.get_default_root_dir())
    root = Path(tempfile.mkdtemp(prefix="flightid-jsbsim-"))
    atexit.register(shutil.rmtree, root, ignore_errors=True)
    (root / "aircraft" / aircraft).mkdir(parents=True)
    for folder in ("engine", "systems"):
        os.symlink(source / folder, root / folder)
    # The aircraft's Systems folder is a real one (the files it ships linked into it), so that an
    # edited system file can stand in it, where JSBSim looks before the package's systems.
    systems = root / "aircraft" / aircraft / "Systems"
    systems.mkdir()
    for entry in (source / "aircraft" / aircraft).iterdir():
        if entry.name == "Systems" and entry.is_dir():
            for item in entry.iterdir():
                os.symlink(item, systems / item.name)
        elif entry.name != f"{aircraft}.xml":
            os.symlink(entry, root / "aircraft" / aircraft / entry.name)
    documents = _documents(aircraft)
    tree = documents[0][1]
    fcs = tree.getroot().find("flight_control")
    if fcs is None:                 # its flight control is all in system files: flightid's channels need one
        fcs = ET.SubElement(tree.getroot(), "flight_control", name="flightid")
    lateral = aircraft_spec(aircraft, airframe)
    if airframe == "bare":
        edited = set()
        if aircraft == "f16":
            _remove_f16_loops(fcs)
        else:
            edited = _feed_scales_the_commands(documents, aircraft, lateral)
        if axis == "longitudinal":
            edited |= _feed_scales_the_commands(documents, aircraft, aircraft_spec(aircraft, airframe, axis))
        for name, system in documents[1:]:
            if name in edited:
                (systems / name).unlink(missing_ok=True)
                system.write(systems / name)
    # Last in the flight control, so that each frame adds the deflection it flies with.
    fcs.append(ET.fromstring(surface_sums_channel(aircraft_spec(aircraft, airframe, axis).surface_positions)))
    # (JSBSim runs systems before the flight control, wherever they stand in the file.)
    engines = engine_count(aircraft)
    tree.getroot().append(ET.fromstring(longitudinal_hold_system(execrate=hold_every_steps, engines=engines)))
    if axis == "longitudinal":
        tree.getroot().append(ET.fromstring(lateral_hold_system(execrate=hold_every_steps, commands=lateral.commands)))
        tree.getroot().append(ET.fromstring(speed_hold_system(execrate=hold_every_steps, engines=engines)))
    tree.write(root / "aircraft" / aircraft / f"{aircraft}.xml")
    return str(root)


_MISSING_PROPERTY = re.compile(r"The property (\S+) does not exist")
#: At most this many properties are made for one model before its load or initial run is refused.
_MOST_MADE = 20


def _property_to_make(error: BaseException, made) -> str | None:
    """The property a JSBSim error reports missing, where it is one more to make; None where the
    error is another, the property was made already, or too many were."""
    missing = _MISSING_PROPERTY.search(str(error))
    if missing is None or missing.group(1) in made or len(made) >= _MOST_MADE:
        return None
    return missing.group(1)


def run_ic(fdm: jsbsim.FGFDMExec) -> None:
    """``fdm.run_ic()``, making (at 0) each property FlightGear would have made that the model
    reads (a pushback, weight on wheels) as JSBSim reports it missing, and running again."""
    made: set[str] = set()
    while True:
        try:
            with quiet_stdout():
                fdm.run_ic()
            return
        except Exception as error:  # JSBSim raises its own BaseException subclasses here
            name = _property_to_make(error, made)
            if name is None:
                raise
            made.add(name)
            fdm.get_property_manager().get_node(name, True)
            # run_ic suspends time while it runs; stopped half way, it leaves it suspended.
            fdm.resume_integration()


def load_aircraft(aircraft: str = "f16", airframe: str = "bare", *, hold_every_steps: int = 4,
                  axis: str = "lateral") -> jsbsim.FGFDMExec:
    """A fresh ``FGFDMExec`` with ``aircraft`` loaded in the given airframe variant for flights on
    ``axis``, its holds (:func:`~flightid.aircraft.systems.longitudinal_hold_system`; on the longitudinal axis
    :func:`~flightid.aircraft.systems.lateral_hold_system`
    too; disengaged) run every ``hold_every_steps`` frames once engaged.

    Some models read properties that FlightGear would have made (a pushback, a radar range);
    each one JSBSim reports missing is made, at 0, and the load tried again.
    """
    _check_aircraft(aircraft, airframe)
    axis_named(axis)
    root = _flightid_root(aircraft, airframe, int(hold_every_steps), axis)
    made: list[str] = []
    while True:
        with quiet_stdout():
            fdm = jsbsim.FGFDMExec(root)
            fdm.set_debug_level(0)
            for name in made:
                fdm.get_property_manager().get_node(name, True)
            try:
                loaded = fdm.load_model(aircraft)
            except Exception as error:  # JSBSim raises its own BaseException subclasses here
                name = _property_to_make(error, made)
                if name is None:
                    raise InputError(f"JSBSim could not load aircraft {aircraft!r}: {str(error).strip()}") from None
                made.append(name)
                continue
        if not loaded:
            raise InputError(f"JSBSim could not load aircraft {aircraft!r}")
        return fdm
