"""Where the project's data lives: one module resolves it for a checkout and an installed wheel.

The data stays in its top-level folders of the repository (``assets/mjcf/``, ``charts/``,
``scenarios/``, ``train/``); the wheel ships the same files as package data under
``smasv_mj/_data/<kind>/`` (``setup.py`` maps the folders there). :func:`data_dir` returns the
installed copy when the package has one and the checkout's folder otherwise, so an editable
install, ``PYTHONPATH=.`` and ``pip install .`` read the same files.

Users' own charts and scenarios live in any folder: every loader takes a file path too, and a
relative ``path`` inside an area file is read relative to that file's folder
(:func:`resolve_beside`).
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path

DATA_KINDS = {
    "mjcf": "assets/mjcf",
    "charts": "charts",
    "scenarios": "scenarios",
    "train": "train",
}
"""Data kind -> its folder in the repository (the wheel's ``smasv_mj/_data/<kind>``)."""

PACKAGE_DATA = "_data"


class DataNotFoundError(FileNotFoundError):
    """The package's data folder is missing (a broken install or a partial checkout)."""


def checkout_root() -> Path | None:
    """The repository root when this package is imported from a checkout, else ``None``."""
    root = Path(__file__).resolve().parents[1]
    if (root / "pyproject.toml").is_file() and all(
        (root / rel).is_dir() for rel in DATA_KINDS.values()
    ):
        return root
    return None


def _installed_dir(kind: str) -> Path | None:
    base = importlib.resources.files("smasv_mj") / PACKAGE_DATA / kind
    # A package installed from a wheel lives on the file system (pip never installs zipped).
    if isinstance(base, Path) and base.is_dir():
        return base
    return None


def data_dir(kind: str) -> Path:
    """The folder of one kind of data: ``"mjcf"``, ``"charts"``, ``"scenarios"``, ``"train"``."""
    if kind not in DATA_KINDS:
        raise ValueError(f"unknown data kind {kind!r}; known: {', '.join(DATA_KINDS)}")
    installed = _installed_dir(kind)
    if installed is not None:
        return installed
    root = checkout_root()
    if root is not None:
        return root / DATA_KINDS[kind]
    raise DataNotFoundError(
        f"smasv_mj's {kind} data not found: neither {Path(__file__).parent / PACKAGE_DATA / kind} "
        f"(installed package) nor the repository folder {DATA_KINDS[kind]}/ exists; "
        "reinstall the package"
    )


def data_file(kind: str, *parts: str) -> Path:
    """A file inside one kind of data, e.g. ``data_file("mjcf", "smasv", "smasv.xml")``."""
    return data_dir(kind).joinpath(*parts)


def resolve_beside(path: str | Path, base_dir: Path) -> Path:
    """``path`` as written in a data file: absolute as is, relative to ``base_dir`` otherwise."""
    p = Path(path).expanduser()
    return p if p.is_absolute() else (Path(base_dir) / p).resolve()
