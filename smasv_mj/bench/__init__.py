"""Benchmarks, one module each, run as ``python -m smasv_mj.bench NAME`` (the names and what
each measures: ``BENCHMARKS`` in ``smasv_mj.bench.__main__``).

Each subcommand lives in its own module ``smasv_mj/bench/<name>.py`` exposing
``add_arguments(parser)`` and ``main(args) -> int``; every one measures our figure and its
reference side by side in one run and prints both with their ratio. A bad option raises
``smasv_mj.inputs.InputError``: one ``error:`` line and exit status 2.
"""
