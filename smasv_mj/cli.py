"""What every command line shares: bad input is one line on stderr and exit status 2.

    @command_line
    def main(argv: list[str] | None = None) -> int:
        ...

Any :class:`smasv_mj.inputs.InputError` (a chart, scenario, configuration, policy or checkpoint
file that is missing, damaged or out of range; the message names the file, the key and what is
allowed) and any ``FileNotFoundError`` escaping ``main`` is printed as ``error: <message>`` on one
line and the command exits 2, never with a traceback.

Run as a program (``argv is None``), ``main`` first takes the current folder off the front of
``sys.path``, where ``python -m`` puts it: a ``.py`` file in the folder a command runs from (a
run folder, say) is then never imported in place of a module the command loads later.
"""

from __future__ import annotations

import functools
import os
import sys
from collections.abc import Callable

from smasv_mj.inputs import InputError

EXIT_BAD_INPUT = 2


def one_line(exc: BaseException) -> str:
    """The exception's message on one line (newlines become ``; ``)."""
    text = str(exc) or type(exc).__name__
    if isinstance(exc, OSError) and exc.filename and exc.strerror:
        text = f"{exc.filename}: {exc.strerror}"
    return "; ".join(part.strip() for part in text.splitlines() if part.strip())


def drop_current_folder_from_path() -> None:
    """Remove the entry ``python -m`` put first on ``sys.path`` for the current folder."""
    if sys.path and sys.path[0] in ("", os.getcwd(), "."):
        del sys.path[0]


def report(exc: BaseException, prog: str | None = None) -> int:
    """Print ``exc`` as one ``error:`` line on stderr; returns the exit status 2."""
    prefix = f"{prog}: " if prog else ""
    print(f"{prefix}error: {one_line(exc)}", file=sys.stderr)
    return EXIT_BAD_INPUT


def command_line(main: Callable[..., int]) -> Callable[..., int]:
    """Decorate a command line's ``main(argv=None)``: project input errors exit 2 with one
    line."""

    @functools.wraps(main)
    def wrapper(argv: list[str] | None = None, *args, **kwargs) -> int:
        if argv is None:
            drop_current_folder_from_path()
        try:
            return main(argv, *args, **kwargs)
        except (InputError, FileNotFoundError, IsADirectoryError, NotADirectoryError) as exc:
            return report(exc)

    return wrapper
