"""The read-only parameter set a ground station may list and read (and not change)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from flightid.errors import InputError
from flightid.testbed.telemetry.encoding import MessageEncoder

PARAM_ID_MAX_CHARS = 16
MAX_PARAMETERS = 64

PARAMETER_REQUESTS = ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET")


class ParameterSet:
    """Named REAL32 values answered to PARAM_REQUEST_LIST and PARAM_REQUEST_READ.

    PARAM_SET is answered with the unchanged value. Requests for another system or component
    are ignored (0 in a target field means any).

    Parameters
    ----------
    values : mapping of str to float
        At most 64 names of 1..16 ASCII characters, in the order of their indices.
    system_id, component_id : int
        Whom requests must be addressed to.

    Raises
    ------
    InputError
        A name is too long or not ASCII, a value is not a number, or there are too many.
    """

    def __init__(self, values: Mapping[str, float], *, system_id: int, component_id: int) -> None:
        checked = {}
        for name, value in values.items():
            if not (isinstance(name, str) and name.isascii() and 0 < len(name) <= PARAM_ID_MAX_CHARS):
                raise InputError(f"MAVLink parameter name {name!r} must be 1..{PARAM_ID_MAX_CHARS} ASCII characters")
            try:
                checked[name] = float(value)
            except (TypeError, ValueError):
                raise InputError(f"MAVLink parameter {name} = {value!r} is not a number") from None
        if len(checked) > MAX_PARAMETERS:
            raise InputError(f"at most {MAX_PARAMETERS} MAVLink parameters, got {len(checked)}")
        self.values = checked
        self._names = list(checked)
        self._system_id = system_id
        self._component_id = component_id

    def answer(self, request: Any, *, encoder: MessageEncoder) -> list[Any]:
        """The PARAM_VALUE messages that answer `request` (none for any other message)."""
        kind = request.get_type()
        if kind not in PARAMETER_REQUESTS or not self._addressed_to_us(request):
            return []
        names = self._names
        if kind == "PARAM_REQUEST_LIST":
            indices = list(range(len(names)))
        elif kind == "PARAM_REQUEST_READ" and request.param_index >= 0:
            indices = [request.param_index] if request.param_index < len(names) else []
        else:
            indices = [names.index(request.param_id)] if request.param_id in self.values else []
        return [self._param_value(index, encoder=encoder) for index in indices]

    def _addressed_to_us(self, request: Any) -> bool:
        return request.target_system in (0, self._system_id) and request.target_component in (0, self._component_id)

    def _param_value(self, index: int, *, encoder: MessageEncoder) -> Any:
        name = self._names[index]
        return encoder.mav.param_value_encode(
            param_id=name.encode("ascii"),
            param_value=self.values[name],
            param_type=encoder.dialect.MAV_PARAM_TYPE_REAL32,
            param_count=len(self._names),
            param_index=index,
        )
