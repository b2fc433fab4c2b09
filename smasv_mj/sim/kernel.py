"""The compiled Fossen callback (``hydro_kernel.c``): build, load, hull tables.

The C source is package data. It is compiled on first use with the system C compiler
(``$CC``, default ``cc``) against the MuJoCo headers shipped in the ``mujoco`` wheel, into a
per-user cache keyed by the source, the MuJoCo version, its headers and the platform, and
loaded through ctypes. The flags keep IEEE double semantics (``-O2 -ffp-contract=off``, no
``-ffast-math``): the kernel's forces are bit-identical to the Python callback's.

Where no compiler or headers are found, or ``SMASV_HYDRO_PURE=1`` is set, :func:`load`
returns None and :func:`unavailable_reason` says why; :class:`~smasv_mj.sim.HydroForces`
then runs its Python callback (same numbers, about 10x slower per physics step).
"""

from __future__ import annotations

import ctypes
import hashlib
import importlib.resources
import os
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

import mujoco

ABI = 1
"""``SMASV_HYDRO_ABI`` of the C source this module mirrors."""

COEFFICIENTS = (
    "m xg Xud Yvd Yrd Xu Yv Yr Nv Nr Xuu Yvv Yrv Yvr Yrr Nvv Nrv Nvr Nrr "
    "one_minus_w slip_per_thrust kappa eps eta gamma lR fn0 kx ky kn"
).split()
"""The ScalarHull attributes copied into the C hull record, in its order (then K)."""

_PROPULSION = "thrust res_a res_b _res_u0 thrust_max speed_gain thrust_tau".split()
"""ScalarHull attributes of the propulsion model, in the C record's order."""

_GEAR_HYDROSTATICS = (
    "max_rudder rudder_tau rudder_rate z0 k_z c_z k_roll c_roll k_pitch c_pitch"
).split()
"""Steering gear and hydrostatic springs, in the C record's order."""

ADDRESSES = "qpos dof act ctrl_cmd ctrl_rate act_thrust ctrl_speed ctrl_thrust body pad".split()
"""The per-hull mjData/mjModel indices, in the C record's order."""


class HullRecord(ctypes.Structure):
    """ctypes mirror of ``smasv_hull`` in ``hydro_kernel.c``."""

    _fields_ = (
        [(n, ctypes.c_double) for n in COEFFICIENTS]
        + [("K", ctypes.c_double * 9)]
        + [(n.lstrip("_"), ctypes.c_double) for n in _PROPULSION]
        + [(n, ctypes.c_double) for n in _GEAR_HYDROSTATICS]
        + [(n, ctypes.c_int32) for n in ADDRESSES]
    )


CALLBACK_TYPE = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)
"""``mjfGeneric`` as ctypes sees it (what ``mujoco.set_mjcb_control`` accepts as a C callback)."""

CFLAGS = ("-O2", "-ffp-contract=off", "-fPIC", "-shared")
"""Compiler flags: optimised, no fused multiply-add, no fast-math: IEEE double as Python."""

_LIB = None
_CALLBACK = None
_ERROR: str | None = None


def _cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(Path.home(), ".cache")
    return Path(base) / "smasv_mj"


def _include_dir() -> Path:
    return Path(mujoco.__file__).parent / "include"


def source() -> str:
    """The kernel's C source (package data)."""
    return importlib.resources.files("smasv_mj.sim").joinpath("hydro_kernel.c").read_text()


def _build(src: str) -> Path:
    inc = _include_dir()
    headers = b"".join(
        (inc / "mujoco" / h).read_bytes()
        for h in ("mjdata.h", "mjmodel.h", "mjtype.h")
        if (inc / "mujoco" / h).exists()
    )
    if not headers:
        raise OSError(f"MuJoCo headers not found under {inc}")
    cc = os.environ.get("CC", "cc")
    key = "\0".join(
        (src, mujoco.__version__, sys.platform, sysconfig.get_platform(), cc, *CFLAGS)
    ).encode()
    tag = hashlib.sha256(key + headers).hexdigest()[:16]
    so = _cache_dir() / f"hydro_{tag}.so"
    if so.exists():
        return so
    so.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=so.parent) as tmp:
        c_file = Path(tmp) / "hydro_kernel.c"
        c_file.write_text(src)
        out = Path(tmp) / so.name
        res = subprocess.run(
            [cc, *CFLAGS, "-I", str(inc), "-o", str(out), str(c_file), "-lm"],
            capture_output=True,
            text=True,
            timeout=120,
        )
        if res.returncode != 0:
            first = (res.stderr.strip().splitlines() or ["no message"])[0]
            raise OSError(f"{cc} failed on hydro_kernel.c: {first}")
        os.replace(out, so)  # atomic: a concurrent build never sees half a file
    return so


def load():
    """The loaded kernel (ctypes CDLL), or None with the reason in :func:`unavailable_reason`."""
    global _LIB, _CALLBACK, _ERROR
    if _LIB is not None or _ERROR is not None:
        return _LIB
    if os.environ.get("SMASV_HYDRO_PURE"):
        _ERROR = "SMASV_HYDRO_PURE is set"
        return None
    try:
        lib = ctypes.CDLL(str(_build(source())))
    except (OSError, subprocess.SubprocessError) as exc:
        _ERROR = f"C kernel unavailable ({exc})"
        return None
    if lib.smasv_hydro_abi() != ABI or lib.smasv_hydro_hull_size() != ctypes.sizeof(HullRecord):
        _ERROR = "C kernel layout does not match smasv_mj.sim.kernel"
        return None
    lib.smasv_hydro_bind.restype = ctypes.c_int
    lib.smasv_hydro_bind.argtypes = [
        ctypes.c_void_p,
        ctypes.c_void_p,
        ctypes.c_int32,
        ctypes.c_double,
        ctypes.c_void_p,
    ]
    lib.smasv_hydro_unbind.restype = None
    lib.smasv_hydro_unbind.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    lib.smasv_hydro_set_previous.restype = None
    lib.smasv_hydro_set_previous.argtypes = [ctypes.c_void_p]
    lib.smasv_hydro_get_previous.restype = ctypes.c_void_p
    lib.smasv_hydro_get_previous.argtypes = []
    _CALLBACK = CALLBACK_TYPE(("smasv_hydro_control", lib))
    _LIB = lib
    return lib


def callback():
    """The C callback as a ctypes function pointer (for ``mujoco.set_mjcb_control``), or None."""
    load()
    return _CALLBACK


def unavailable_reason() -> str | None:
    """Why the kernel is not used (None when it is)."""
    load()
    return _ERROR


def c_address(fn) -> int | None:
    """The C address of a ctypes function pointer; None for anything else (a Python callable)."""
    if isinstance(fn, ctypes._CFuncPtr):  # noqa: SLF001 - the public type has no other name
        return ctypes.cast(fn, ctypes.c_void_p).value
    return None
