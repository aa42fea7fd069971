"""Reading user files with one clear error line, and writing files atomically."""

from __future__ import annotations

from pathlib import Path

from flightid.errors import InputError


def read_text(path: str | Path, *, what: str) -> str:
    """The text of ``path``; an unreadable file is an :class:`InputError` naming it and ``what`` it is."""
    path = Path(path)
    try:
        return path.read_text()
    except OSError as error:
        raise InputError(f"{path}: cannot read {what} ({error.strerror})") from None


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` to a temporary file beside ``path`` and rename it into place.

    A reader (or an interrupted run) sees either the old file or the whole new one, never a
    half-written file.
    """
    path = Path(path)
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(text)
    temporary.replace(path)
    return path
