"""Reading users' files safely: one error type and one style for every bad input.

Every error a file or value given to the project can cause is an :class:`InputError` (a
``ValueError``): ``ChartError``, ``ScenarioError``, ``ConfigError`` and ``PolicyError``
subclass it. Its message names the file, the key and the allowed range, so that a command line
prints it as one line (``smasv_mj.cli``).

The readers here refuse, before reading anything: a missing path, a folder, a device, a pipe
(``/dev/zero`` would be read until memory ran out) and a file above a size limit; text must be
UTF-8. Pure standard library: the chart, scenario and agent modules all use it.
"""

from __future__ import annotations

import math
import os
import stat
import sys
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

MAX_TEXT_BYTES = 4 * 1024 * 1024
"""Largest configuration, chart or scenario file read (4 MiB; the shipped ones are < 4 KiB)."""


class InputError(ValueError):
    """A file or value given to the project is invalid; the message names the file, the key
    and what is allowed."""


def check_regular_file(path, what: str, error=InputError, *, max_bytes: int | None = None) -> int:
    """The size of ``path`` in bytes, or ``error`` unless it is an existing regular file (not a
    folder, device or pipe) of at most ``max_bytes``."""
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise error(f"{p}: {what} not found") from None
    except OSError as exc:
        raise error(f"{p}: cannot read the {what}: {exc.strerror or exc}") from None
    if stat.S_ISDIR(st.st_mode):
        raise error(f"{p}: is a folder; the {what} must be a regular file")
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{p}: is a device or pipe; the {what} must be a regular file")
    if max_bytes is not None and st.st_size > max_bytes:
        raise error(
            f"{p}: {st.st_size:,} bytes; allowed at most {max_bytes:,} bytes for the {what}"
        )
    return st.st_size


def read_bytes(path, what: str, error=InputError, *, max_bytes: int = MAX_TEXT_BYTES) -> bytes:
    """The bytes of a regular file of at most ``max_bytes`` (``error`` otherwise)."""
    check_regular_file(path, what, error, max_bytes=max_bytes)
    try:
        with open(path, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise error(f"{path}: cannot read the {what}: {exc.strerror or exc}") from None
    if len(data) > max_bytes:  # grew while being read
        raise error(f"{path}: grew past {max_bytes:,} bytes while read; allowed at most that")
    return data


def read_text(path, what: str, error=InputError, *, max_bytes: int = MAX_TEXT_BYTES) -> str:
    """A UTF-8 text file (``error`` naming the file and the byte offset otherwise)."""
    data = read_bytes(path, what, error, max_bytes=max_bytes)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(
            f"{path}: not UTF-8 text (byte {exc.start}: {data[exc.start : exc.start + 1]!r})"
        ) from None


def read_toml(path, what: str, error=InputError) -> dict:
    """A TOML file as a dict (``error`` naming the file for any problem)."""
    text = read_text(path, what, error)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise error(f"{path}: not valid TOML: nested too deeply") from None


def number(
    where: str,
    key: str,
    value,
    lo: float,
    hi: float,
    error=InputError,
    *,
    unit: str = "",
    lo_open: bool = False,
) -> float:
    """``value`` as a float, or ``error`` naming ``where`` and ``key`` with the allowed range
    unless it is a finite real number (not a bool) in ``[lo, hi]`` (``(lo, hi]`` when
    ``lo_open``)."""
    u = f" {unit}" if unit else ""
    rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]{u}"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise error(
            f"{where}: {key} must be a number in {rng}, got {type(value).__name__} {value!r}"
        )
    try:
        v = float(value)
    except OverflowError:
        raise error(f"{where}: {key} = {value}: out of range, allowed {rng}") from None
    if not math.isfinite(v):
        raise error(f"{where}: {key} = {v}: must be a finite number in {rng}")
    if v < lo or v > hi or (lo_open and v == lo):
        raise error(f"{where}: {key} = {value!r}: out of range, allowed {rng}")
    return v
