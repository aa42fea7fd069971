"""``flightid estimators``: every identifier and control law there is by name, what each is and its options.

The built-ins, the named variants, the installed entry points (groups ``flightid.estimators`` and
``flightid.controllers``); with names, those only (a ``module:Class`` too), each option with the
line its class's docstring gives it. docs/extending.md says how to add one.
"""

from __future__ import annotations

import argparse
import inspect
import re

from flightid.errors import InputError


def parameter_lines(cls: type) -> dict[str, str]:
    """``{parameter: the first sentence of its description, else its type}`` from the numpydoc
    Parameters section of the class's docstring (or its ``__init__``'s)."""
    described: dict[str, str] = {}
    for doc in (inspect.getdoc(cls), inspect.getdoc(cls.__init__)):
        lines = (doc or "").splitlines()
        start = next((i + 2 for i, line in enumerate(lines[:-1])
                      if line.strip() == "Parameters" and re.fullmatch(r"-{3,}", lines[i + 1].strip())), None)
        if start is None:
            continue
        names, kind, paragraph = [], "", []
        for line in [*lines[start:], ""]:
            if line.startswith(" "):
                paragraph.append(line.strip())
                continue
            text = " ".join(paragraph)
            sentence = re.split(r"(?<=\.)\s+(?=[A-Z])", text, maxsplit=1)[0] if text else kind
            for name in names:
                described.setdefault(name, sentence)
            if not line.strip() or re.fullmatch(r"-{3,}", line.strip()):
                names = []
                if not line.strip():
                    break
                continue
            head, _, kind = line.partition(":")
            names, kind, paragraph = [n.strip() for n in head.split(",")], kind.strip(), []
    return described


def _default(value) -> str:
    return "required" if value is inspect.Parameter.empty else repr(value)


def _option_lines(options: dict | None, described: dict[str, str], *, detail: bool) -> list[str]:
    if options is None:
        return ["      options: any keyword (**options)"]
    if not options:
        return ["      options: none"]
    if not detail:
        return ["      options: " + ", ".join(f"{name}={_default(default)}" for name, default in options.items())]
    return [f"      {name} = {_default(default)}" + (f": {described[name]}" if described.get(name) else "")
            for name, default in options.items()]


def describe_method(method, *, detail: bool) -> list[str]:
    """The lines of one identifier: name, kind, what it is, its options."""
    from flightid.identification.registry import estimator_options

    where = method.target + (f", from {method.source}" if method.source else "")
    try:
        cls = method.estimator_class()
    except InputError as error:
        return [f"  {method.name:<12} {method.kind:<12} cannot be loaded: {error}"]
    lines = [f"  {method.name:<12} {method.kind:<12} {method.description.rstrip('.')} ({where})"]
    if method.variant is not None:
        settings = ", ".join(f"{k}={v!r}" for k, v in method.variant.options.items())
        scaled = ", ".join(f"{key} from the start model" for key in method.variant.scaled_keys)
        lines.append(f"      {method.base} with {', '.join(filter(None, (settings, scaled)))}")
        return lines
    options = estimator_options(cls)
    return lines + _option_lines(options, parameter_lines(cls), detail=detail)


def describe_law(law, *, detail: bool) -> list[str]:
    """The lines of one control law: name, kind, what it is, its options."""
    where = law.target + (f", from {law.source}" if law.source else "")
    try:
        cls = law.law_class
    except InputError as error:
        return [f"  {law.name:<16} {law.kind:<12} cannot be loaded: {error}"]
    return ([f"  {law.name:<16} {law.kind:<12} {law.description.rstrip('.')} ({where})"]
            + _option_lines(law.options, parameter_lines(cls), detail=detail))


def estimators_text(names: list[str]) -> str:
    """The listing: every method and law, or (``names``) the ones named, with each option's line."""
    from flightid.control.base import CONTROLLER_GROUP, LAW_CONTEXT, available_laws, resolve_law
    from flightid.identification.registry import (
        ESTIMATOR_GROUP,
        UnknownMethodError,
        available_methods,
        resolve_method,
    )

    if not names:
        lines = [f"identifiers (--estimator, [estimator] method; built-ins, variants, entry points of group "
                 f"{ESTIMATOR_GROUP}, or any module:Class):"]
        for method in available_methods():
            lines += describe_method(method, detail=False)
        lines += ["", f"control laws (--controller, [controller] law; entry points of group {CONTROLLER_GROUP}, "
                  "or any module:Class):"]
        for law in available_laws():
            lines += describe_law(law, detail=False)
        lines += ["", "a law's constructor may also name what the loop knows before the flight:",
                  *(f"  {key}: {what}" for key, what in LAW_CONTEXT.items()),
                  "", "flightid estimators NAME ... describes each option of those named (docs/extending.md: "
                  "how to add one)"]
        return "\n".join(lines)
    lines = []
    for name in names:
        try:
            lines += describe_method(resolve_method(name), detail=True)
        except UnknownMethodError:
            try:
                lines += describe_law(resolve_law(name), detail=True)
            except InputError:
                raise InputError(f"{name!r}: no identifier or control law goes by that name; flightid estimators "
                                 "lists them") from None
    return "\n".join(lines)


def run_estimators(args: argparse.Namespace) -> int:
    print(estimators_text(args.names))
    return 0


def add_parsers(subparsers) -> None:
    parser = subparsers.add_parser(
        "estimators", help="list every identifier and control law by name, with its options",
        description=__doc__.splitlines()[0].split(": ", 1)[1])
    parser.add_argument("names", nargs="*", metavar="NAME",
                        help="identifiers or laws to describe option by option (default: list all)")
    parser.set_defaults(func=run_estimators)
