"""Dispatcher for ``python -m smasv_mj.bench NAME``."""

from __future__ import annotations

import argparse
import importlib
import sys

from smasv_mj.cli import command_line

BENCHMARKS = {
    "physics": "hull scene steps/s with the Fossen callback vs without hydrodynamics",
    "astar": "our A* vs pyastar2d on 1000^2 and 4000^2 grids",
    "lidar": "cost of the 24 beams per control step",
    "env": "control steps/s per task vs the raw MuJoCo loop",
    "sac": "SAC updates/s vs Stable-Baselines3, fraction of matmul peak",
    "render": "episode renderer frames/s at 640x480",
    "collect": "learner updates/s with parallel experience collectors vs without",
    "solve": "wall time and episodes until 95 % validation success, default vs candidates",
    "policy": "cost per call of a policy file's rule layers vs its actor alone",
}


@command_line
def main(argv: list[str] | None = None) -> int:
    """Run one benchmark; a bad option or file is one ``error:`` line and exit status 2."""
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = argparse.ArgumentParser(prog="python -m smasv_mj.bench", description=__doc__)
    sub = parser.add_subparsers(dest="name", required=True)
    # Only the chosen benchmark's module is imported (they import torch or MuJoCo): a bare
    # --help lists the names at once.
    chosen = next((a for a in argv if not a.startswith("-")), None)
    for name, help_text in BENCHMARKS.items():
        p = sub.add_parser(name, help=help_text.replace("%", "%%"))
        if name != chosen:
            continue
        try:
            module = importlib.import_module(f"smasv_mj.bench.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"smasv_mj.bench.{name}":
                raise
            p.set_defaults(_missing=True)
            continue
        module.add_arguments(p)
        p.set_defaults(_module=module)
    args = parser.parse_args(argv)
    if getattr(args, "_missing", False):
        parser.error(f"benchmark {args.name!r} is not implemented yet")
    return int(args._module.main(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
