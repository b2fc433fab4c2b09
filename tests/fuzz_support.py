"""Helpers of the input fuzz suites: a TOML writer that can write what users may type (nan,
inf, huge integers, nested tables), nasty values, and the outcome tally."""

from __future__ import annotations

import collections
import json
import math
import re

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

FUZZ = settings(
    derandomize=True,  # the same inputs on every run: CI is deterministic
    max_examples=100,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    print_blob=False,
)

OUTCOMES: collections.Counter = collections.Counter()
"""(suite, outcome) -> count over this session: ``ok`` (loaded, invariants hold) or
``refused`` (the project's error naming the file)."""
SUITES = ("chart", "image", "scenario", "config", "action", "policy", "checkpoint")


def corpus_report() -> tuple[str, int, bool]:
    """(a line of the outcome counts, the corpus size, whether every suite ran)."""
    total = sum(OUTCOMES.values())
    ran = {suite for suite, _ in OUTCOMES}
    lines = [f"{s}: " + ", ".join(f"{o} {n}" for (s2, o), n in sorted(OUTCOMES.items()) if s2 == s)
             for s in SUITES if s in ran]  # fmt: skip
    return f"fuzz corpus: {total} inputs ({'; '.join(lines)})", total, ran >= set(SUITES)


_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{toml_key(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def toml_key(k: str) -> str:
    return k if _BARE.match(k) else json.dumps(k)


def toml_dumps(d: dict) -> str:
    return "".join(f"{toml_key(k)} = {toml_value(v)}\n" for k, v in d.items())


NASTY_NUMBERS = [
    math.nan,
    math.inf,
    -math.inf,
    1e300,
    -1e300,
    10**30,
    -(10**30),
    0,
    0.0,
    -1,
    -1.0,
    1e-300,
    1e-9,
    1e9,
    0.5,
    2**63,
]
NASTY_OTHER = [True, False, "", "x", "1.0", [], [1], [1, 2, 3], [math.nan, 0.0], {}, {"a": 1}]

nasty = st.one_of(
    st.sampled_from(NASTY_NUMBERS),
    st.sampled_from(NASTY_OTHER),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(min_value=-1e4, max_value=1e4),
)
"""A value a user might type where a number, string or table was expected."""


def byte_damage(data: bytes, draw) -> tuple[str, bytes]:
    """One damage applied to a file's bytes: a flipped byte, a truncation, emptied, garbage
    appended or a non-UTF-8 byte inserted."""
    kind = draw(st.sampled_from(["flip", "flip", "truncate", "empty", "append", "insert"]))
    if kind == "empty" or not data:
        return kind, b""
    if kind == "flip":
        i = draw(st.integers(0, len(data) - 1))
        bit = draw(st.integers(0, 7))
        return kind, data[:i] + bytes([data[i] ^ (1 << bit)]) + data[i + 1 :]
    if kind == "truncate":
        return kind, data[: draw(st.integers(0, len(data) - 1))]
    if kind == "append":
        return kind, data + draw(st.binary(min_size=1, max_size=64))
    i = draw(st.integers(0, len(data)))
    return kind, data[:i] + b"\xff\xfe" + data[i:]
