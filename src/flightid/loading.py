"""Objects named ``module:attribute``, imported on demand (a researcher's identifier or control law)."""

from __future__ import annotations

import importlib

from flightid.errors import InputError

__all__ = ["load_object"]


def load_object(target: str, *, what: str, example: str):
    """The object ``module:attribute`` names (``attribute`` may be dotted, ``Outer.Inner``), its module
    imported on demand; an :class:`~flightid.errors.InputError` of one line, starting with ``what``,
    when the name is malformed or the module or the attribute is missing (``example``: a name of the
    right form, for the message)."""
    module_name, colon, attribute = (part.strip() for part in target.partition(":"))
    if not (colon and module_name and attribute):
        raise InputError(f"{what}: {target!r} is not module:Class; expected e.g. {example}")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as error:
        if error.name and (module_name == error.name or module_name.startswith(error.name + ".")):
            raise InputError(f"{what}: no module named {error.name!r}; expected an importable module (installed, "
                             "or on PYTHONPATH)") from None
        raise InputError(f"{what}: importing {module_name!r} failed: {error}") from None
    except Exception as error:  # the researcher's module failed while importing: say so in one line
        raise InputError(f"{what}: importing {module_name!r} failed: {type(error).__name__}: {error}") from None
    value = module
    for part in attribute.split("."):
        try:
            value = getattr(value, part)
        except AttributeError:
            raise InputError(f"{what}: module {module_name!r} has no {attribute!r}; expected the name of a class "
                             "defined in it") from None
    return value
