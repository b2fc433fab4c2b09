"""Package data that lives outside the package folder.

The data keeps its top-level folders in the repository (``assets/mjcf/``, ``charts/``,
``scenarios/``, ``train/``); here they become the packages ``smasv_mj._data.<kind>`` of the wheel,
so an installed package reads the same files (``smasv_mj/resources.py`` finds either).
Everything else is in ``pyproject.toml``.
"""

from pathlib import Path

from setuptools import find_namespace_packages, setup

# Kept equal to smasv_mj.resources.DATA_KINDS (tests/test_install.py checks).
DATA_DIRS = {
    "mjcf": "assets/mjcf",
    "charts": "charts",
    "scenarios": "scenarios",
    "train": "train",
}


def _data_packages() -> dict[str, str]:
    """``smasv_mj._data.<kind>[.<sub>...]`` -> its folder, one per folder (data only)."""
    out = {}
    for kind, folder in DATA_DIRS.items():
        for d in sorted([Path(folder), *Path(folder).rglob("*")]):
            if d.is_dir() and d.name != "__pycache__":
                rel = d.relative_to(folder).parts
                out[".".join(("smasv_mj", "_data", kind, *rel))] = d.as_posix()
    return out


DATA_PACKAGES = _data_packages()

setup(
    packages=find_namespace_packages(include=["smasv_mj", "smasv_mj.*"], exclude=["*__pycache__"])
    + list(DATA_PACKAGES),
    package_dir={"": ".", **DATA_PACKAGES},
    package_data={
        # the shipped policy and its model card (load_policy("pretrained"))
        "smasv_mj.agents.pretrained": ["*.pt", "*.md"],
        "smasv_mj.sim": ["hydro_kernel.c"],  # compiled on first use (smasv_mj/sim/kernel.py)
        **{pkg: ["*"] for pkg in DATA_PACKAGES},
    },
    exclude_package_data={pkg: ["*.pyc"] for pkg in DATA_PACKAGES},
)
