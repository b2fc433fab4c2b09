"""``python -m smasv_mj.viz curves``: training curves (the paper's Fig. 12) as a PNG.

    python -m smasv_mj.viz curves runs/env_train__sac__1__main --out renders/curves.png
    python -m smasv_mj.viz curves runs/compare_env_train/curves.csv --out renders/fig12.png

Sources are run folders (TensorBoard events in ``tb/``, else ``episodes.csv``) and/or the
``curves.csv`` of ``python -m smasv_mj.compare``; they share one axis.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from smasv_mj.cli import command_line, report


@command_line
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m smasv_mj.viz",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("curves", help="average return over training from runs or curves.csv")
    c.add_argument("sources", nargs="+", type=Path)
    c.add_argument("--out", type=Path, default=Path("renders/training_curves.png"))
    c.add_argument("--window", type=int, default=20, help="moving-average window, episodes")
    c.add_argument("--width", type=int, default=900)
    c.add_argument("--height", type=int, default=500)
    args = parser.parse_args(argv)
    from smasv_mj.viz.plots import plot_training_curves

    try:
        out = plot_training_curves(
            args.sources, args.out, window=args.window, size_px=(args.width, args.height)
        )
    except ValueError as exc:  # a source that holds no curve
        return report(exc)
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
