"""Fuzz suite over the text inputs: chart area files, chart images, scenario files, training
configurations and actions through ``env.step``.

Every generated input either loads cleanly (and then what it loaded is possible: a grid of at
least 4 x 4 cells, start and goal on water and apart, ...) or raises the project's own error
(an ``InputError``, a ``ValueError`` subclass) naming the file. Any other exception, a hang or
memory exhaustion fails the test. Inputs are derandomised: the same corpus on every run.
"""

from __future__ import annotations

import copy
import gc
import itertools
import math
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
from fuzz_support import FUZZ, OUTCOMES, byte_damage, corpus_report, nasty, toml_dumps
from hypothesis import given, settings
from hypothesis import strategies as st

from smasv_mj import chart
from smasv_mj.chart.areas import MIN_START_GOAL_M
from smasv_mj.chart.core import MIN_GRID_SIDE
from smasv_mj.inputs import InputError
from smasv_mj.traffic import load_scenario, scenario_chart

_n = itertools.count()


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


def _write(work: Path, text: str | bytes, suffix=".toml") -> Path:
    p = work / f"in_{next(_n):05d}{suffix}"
    if isinstance(text, bytes):
        p.write_bytes(text)
    else:
        p.write_text(text, encoding="utf-8")
    return p


def _refused(suite: str, path: Path, exc: InputError) -> None:
    assert str(path) in str(exc), f"the error does not name the file: {exc}"
    OUTCOMES[suite, "refused"] += 1


# --- chart area files -------------------------------------------------------------------------
ENV_TRAIN = {
    "title": "fuzz sea",
    "source": "env_train",
    "cell_m": 200.0,
    "x_min_nm": -1.0,
    "y_min_nm": -5.0,
    "width_nm": 14.0,
    "height_nm": 10.0,
    "start_xy_nm": [0.0, 0.0],
    "goal_xy_nm": [12.0, 0.0],
    "obstacle": [
        {"name": "ob1", "x_nm": 2.0, "y_nm": 1.2, "radius_nm": 0.3},
        {"name": "ob2", "x_nm": 6.0, "y_nm": -1.0, "radius_nm": 0.4},
    ],
}
GSHHG = {
    "title": "fuzz dover",
    "source": "gshhg",
    "resolution": "c",
    "cell_m": 2000.0,
    "bbox": [0.8, 50.6, 2.3, 51.4],
    "start_lonlat": [1.0, 50.75],
    "goal_lonlat": [2.0, 51.25],
}
AREA_KEYS = sorted({*ENV_TRAIN, *GSHHG, "path", "metres_per_pixel", "safety_depth_m", "bogus"})


@st.composite
def area_docs(draw):
    doc = copy.deepcopy(draw(st.sampled_from([ENV_TRAIN, ENV_TRAIN, ENV_TRAIN, GSHHG])))
    for _ in range(draw(st.integers(1, 3))):
        op = draw(
            st.sampled_from(
                ["set", "set", "delete", "obstacle", "place", "scale", "scale", "scale"]
            )
        )
        if op == "scale":  # a plausible edit: most stay valid, some push a start onto a cylinder
            key = draw(st.sampled_from(sorted(doc)))
            if isinstance(doc[key], (int, float)) and not isinstance(doc[key], bool):
                doc[key] = doc[key] * draw(st.floats(0.3, 3.0))
        elif op == "set":
            doc[draw(st.sampled_from(AREA_KEYS))] = draw(nasty)
        elif op == "delete" and doc:
            doc.pop(draw(st.sampled_from(sorted(doc))))
        elif op == "obstacle" and isinstance(doc.get("obstacle"), list) and doc["obstacle"]:
            ob = doc["obstacle"][draw(st.integers(0, len(doc["obstacle"]) - 1))]
            if isinstance(ob, dict):
                ob[draw(st.sampled_from(["name", "x_nm", "y_nm", "radius_nm", "colour"]))] = draw(
                    nasty
                )
        elif op == "place":
            key = "start_xy_nm" if doc.get("source") == "env_train" else "start_lonlat"
            doc[key] = draw(
                st.sampled_from(
                    [
                        [2.0, 1.2],  # on an obstacle's centre
                        [2.1, 1.3],  # inside it
                        [12.0, 0.0],  # on the goal
                        [12.05, 0.0],  # within the goal radius
                        [500.0, 0.0],  # 900 km off the chart
                        [1.0, 51.3],  # gshhg: on land (England)
                        [2.2, 50.65],  # gshhg: on land (France)
                        [-1e300, 1e300],
                    ]
                )
            )
    return doc


def _check_chart(c) -> None:
    ny, nx = c.grid.shape
    assert min(ny, nx) >= MIN_GRID_SIDE and ny * nx <= chart.MAX_GRID_CELLS
    assert np.isfinite(c.cell_m) and c.cell_m > 0
    for pt in (c.default_start, c.default_goal):
        assert pt is not None and all(math.isfinite(v) for v in pt)
        assert c.navigable_xy(*pt)
    assert math.dist(c.default_start, c.default_goal) >= MIN_START_GOAL_M


@FUZZ
@given(doc=area_docs(), damage=st.data())
def test_fuzz_chart_area_files(work, doc, damage):
    text = toml_dumps(doc)
    if damage.draw(st.integers(0, 9)) == 0:
        _, data = byte_damage(text.encode(), damage.draw)
        path = _write(work, data)
    else:
        path = _write(work, text)
    try:
        c = chart.load(path, cache=False)
    except InputError as exc:
        _refused("chart", path, exc)
        return
    _check_chart(c)
    OUTCOMES["chart", "ok"] += 1


# --- chart images -----------------------------------------------------------------------------
def _png(w: int, h: int, body: bytes | None = None) -> bytes:
    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    ihdr = struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)
    if body is None:
        raw = b"".join(b"\x00" + bytes([255 if (x // 4 + y // 4) % 5 else 0 for x in range(w)])
                       for y in range(h))  # fmt: skip
        body = zlib.compress(raw)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", body) + chunk(b"IEND", b"")


@settings(FUZZ, max_examples=60)
@given(
    w=st.sampled_from([1, 3, 16, 40, 40, 20000, 2**31 - 1]),
    h=st.sampled_from([1, 3, 16, 40, 40, 20000]),
    header_only=st.booleans(),
    mpp=st.sampled_from([10.0, 25.0, 2.5, 10.0, 1e-9, 1e9, math.nan, math.inf, -5.0, 0.0]),
    damage=st.data(),
)
def test_fuzz_chart_images(work, w, h, header_only, mpp, damage):
    small = w * h <= 40 * 40
    data = _png(w, h, body=b"" if header_only or not small else None)
    if damage.draw(st.integers(0, 3)) == 0:
        _, data = byte_damage(data, damage.draw)
    path = _write(work, data, ".png")
    try:
        c = chart.load(path, cell_m=mpp, cache=False)
    except InputError as exc:
        _refused("image", path, exc)
        return
    assert c.grid.shape == (h, w) and min(h, w) >= MIN_GRID_SIDE
    OUTCOMES["image", "ok"] += 1


@pytest.mark.parametrize("target", ["/dev/zero", "folder", "missing"])
def test_image_paths_that_are_not_files_are_refused_before_reading(work, target):
    if target == "folder":
        target = str(work / "a_folder.png")
        Path(target).mkdir(exist_ok=True)
    elif target == "missing":
        target = str(work / "nothing_here.png")
    area = _write(
        work,
        toml_dumps({"title": "x", "source": "image", "path": target, "metres_per_pixel": 10.0}),
    )
    with pytest.raises(InputError) as info:
        chart.load(area, cache=False)
    assert str(area) in str(info.value) and target in str(info.value)


# --- scenario files ---------------------------------------------------------------------------
OPEN_SEA = {
    "description": "fuzz",
    "chart": "open_sea",
    "time_limit_min": 30,
    "bounds": {"north_min_nm": -3.0, "north_max_nm": 14.0, "east_min_nm": -8.0, "east_max_nm": 8.0},
    "own": {
        "start": {"north_nm": 0.0, "east_nm": 0.0},
        "goal": {"north_nm": 12.0, "east_nm": 0.0},
        "speed_kn": 12.0,
    },
    "targets": [
        {
            "name": "ts01",
            "behaviour": "constant_course",
            "speed_kn": 12.0,
            "bearing_deg": 0.0,
            "tcpa_min": 12.0,
        }
    ],
    "obstacles": [{"name": "rock", "north_nm": 6.0, "east_nm": 3.0, "radius_m": 200.0}],
}
ON_ENV_TRAIN = {
    "chart": "env_train",
    "time_limit_min": 60,
    "own": {"start": {"north_nm": 0.0, "east_nm": 0.0}, "goal": {"north_nm": 0.0, "east_nm": 8.0}},
}
SCENARIO_PATHS = [
    ("time_limit_min",),
    ("time_limit_s",),
    ("safe_distance_nm",),
    ("chart",),
    ("bounds", "north_max_nm"),
    ("bounds", "east_min_nm"),
    ("own", "speed_kn"),
    ("own", "heading_deg"),
    ("own", "start", "north_nm"),
    ("own", "goal", "east_nm"),
    ("own", "goal"),
    ("targets", 0, "speed_kn"),
    ("targets", 0, "bearing_deg"),
    ("targets", 0, "tcpa_min"),
    ("targets", 0, "range_nm"),
    ("targets", 0, "behaviour"),
    ("targets", 0, "name"),
    ("obstacles", 0, "radius_m"),
    ("obstacles", 0, "north_nm"),
    ("bogus",),
]
PLACEMENTS = [
    ("own", "goal", {"north_nm": 0.0, "east_nm": 0.0}),  # goal on the start
    ("own", "goal", {"north_nm": 0.05, "east_nm": 0.0}),  # inside the goal radius
    ("own", "start", {"north_nm": 6.0, "east_nm": 3.0}),  # inside the rock
    ("own", "start", {"north_nm": 500.0, "east_nm": 0.0}),  # 900 km off the chart
    ("own", "start", {"north_nm": 1.2, "east_nm": 2.0}),  # env_train: on obstacle ob1
    ("time_limit_min", None, 1e-9),
    ("time_limit_min", None, 2.0),  # too short to reach goal or encounter
    ("own", "route", [{"north_nm": 0.0, "east_nm": 0.0}]),
]


def _set(doc, path, value) -> None:
    cur = doc
    for p in path[:-1]:
        if isinstance(cur, dict) and isinstance(p, str):
            cur = cur.setdefault(p, {})
        elif isinstance(cur, list) and isinstance(p, int) and p < len(cur):
            cur = cur[p]
        else:
            return
    if isinstance(cur, dict) and isinstance(path[-1], str):
        cur[path[-1]] = value
    elif isinstance(cur, list) and isinstance(path[-1], int) and path[-1] < len(cur):
        cur[path[-1]] = value


@st.composite
def scenario_docs(draw):
    doc = copy.deepcopy(draw(st.sampled_from([OPEN_SEA, OPEN_SEA, ON_ENV_TRAIN])))
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["set", "set", "delete", "place", "scale", "scale"]))
        if op == "scale":  # a plausible edit of a number: most stay valid
            path = draw(st.sampled_from(SCENARIO_PATHS))
            v = _get(doc, path)
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                _set(doc, path, v * draw(st.floats(0.5, 2.0)))
        elif op == "set":
            _set(doc, draw(st.sampled_from(SCENARIO_PATHS)), draw(nasty))
        elif op == "delete":
            path = draw(st.sampled_from(SCENARIO_PATHS))
            _set(doc, path, None)
            parent = doc
            for p in path[:-1]:
                parent = parent.get(p) if isinstance(parent, dict) else None
            if isinstance(parent, dict):
                parent.pop(path[-1], None)
        else:
            table, key, value = draw(st.sampled_from(PLACEMENTS))
            if key is None:
                doc[table] = value
            elif isinstance(doc.get(table), dict):
                if key == "route":
                    doc[table].pop("goal", None)
                doc[table][key] = value
    return _drop_none(doc)


def _get(doc, path):
    """The value at ``path`` (keys and list indices), or None where there is none."""
    cur = doc
    for p in path:
        if isinstance(cur, dict) and p in cur:
            cur = cur[p]
        elif isinstance(cur, list) and isinstance(p, int) and p < len(cur):
            cur = cur[p]
        else:
            return None
    return cur


def _drop_none(x):
    if isinstance(x, dict):
        return {k: _drop_none(v) for k, v in x.items() if v is not None}
    if isinstance(x, list):
        return [_drop_none(v) for v in x if v is not None]
    return x


@FUZZ
@given(doc=scenario_docs(), damage=st.data())
def test_fuzz_scenario_files(work, doc, damage):
    text = toml_dumps(doc)
    if damage.draw(st.integers(0, 9)) == 0:
        _, data = byte_damage(text.encode(), damage.draw)
        path = _write(work, data)
    else:
        path = _write(work, text)
    try:
        sc = load_scenario(path)
        c = scenario_chart(sc)
    except InputError as exc:
        _refused("scenario", path, exc)
        return
    own = sc.own
    assert math.dist((own.initial.north, own.initial.east), own.goal) >= MIN_START_GOAL_M
    assert c.navigable_xy(own.initial.east, own.initial.north)
    assert c.navigable_xy(own.goal[1], own.goal[0])
    for o in sc.obstacles:
        assert math.dist((o.north, o.east), (own.initial.north, own.initial.east)) > o.radius
    if sc.time_limit_s is not None:
        assert sc.time_limit_s >= 60.0
    OUTCOMES["scenario", "ok"] += 1


# --- training configurations ------------------------------------------------------------------
BASE_CONFIG = {
    "task": "gym:Pendulum-v1",
    "algo": "sac",
    "total_steps": 8000,
    "eval_every": 2000,
    "eval_episodes": 3,
    "checkpoint_every": 0,
    "sac": {"learning_starts": 1000, "actor_hidden": [64, 64], "critic_hidden": [64, 64]},
}
CONFIG_PATHS = [
    ("task",),
    ("algo",),
    ("total_steps",),
    ("seed",),
    ("eval_every",),
    ("eval_episodes",),
    ("checkpoint_every",),
    ("torch_threads",),
    ("device",),
    ("sac", "learning_starts"),
    ("sac", "actor_hidden"),
    ("sac", "buffer_size"),
    ("sac", "batch_size"),
    ("sac", "gamma"),
    ("sac", "target_entropy"),
    ("sac", "q_lr"),
    ("ppo", "n_steps"),
    ("task_options",),
    ("bogus",),
]
EVIL_TASKS = [
    "gym:os:system",
    "gym:fuzz_marker_module:Env-v0",
    "gym:NoSuchEnv-v9",
    "gym:",
    "",
    "env_train",
    "no_such_task",
    "gym:CartPole-v1",
]


@st.composite
def config_docs(draw):
    doc = copy.deepcopy(BASE_CONFIG)
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(CONFIG_PATHS))
        value = draw(st.sampled_from(EVIL_TASKS)) if path == ("task",) else draw(nasty)
        _set(doc, path, value)
    return doc


def _toml_with_tables(doc: dict) -> str:
    top = {k: v for k, v in doc.items() if not isinstance(v, dict)}
    text = toml_dumps(top)
    for k, v in doc.items():
        if isinstance(v, dict):
            text += f"\n[{k}]\n" + toml_dumps(v)
    return text


@FUZZ
@given(doc=config_docs(), damage=st.data())
def test_fuzz_training_configs(work, doc, damage):
    from smasv_mj.train import apply_algo_flags, build_configs  # noqa: F401

    text = _toml_with_tables(doc)
    if damage.draw(st.integers(0, 9)) == 0:
        _, data = byte_damage(text.encode(), damage.draw)
        path = _write(work, data)
    else:
        path = _write(work, text)
    try:
        run, algo_cfg = build_configs(path, {})
    except InputError as exc:
        _refused("config", path, exc)
        return
    assert ":" not in run.task[4:] if run.task.startswith("gym:") else True
    assert 1 <= run.total_steps <= 10**12
    OUTCOMES["config", "ok"] += 1


# --- actions through env.step -----------------------------------------------------------------
@pytest.fixture(scope="module")
def env():
    from smasv_mj.tasks import gym as task_gym

    e = task_gym.make("env_train", seed=0)
    e.reset(seed=0)
    yield e
    e.close()
    del e
    gc.collect()  # free the MuJoCo physics now, not in a later test's garbage collection


actions = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 0.0, 1.0, -1.0]),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=0, max_size=3),
)


@settings(FUZZ, max_examples=60)
@given(action=actions)
def test_fuzz_actions_through_env_step(env, action):
    a = np.asarray(action, dtype=np.float64)
    try:
        obs, reward, terminated, truncated, _ = env.step(a)
    except ValueError as exc:
        # The task's own message: the action is named with what is allowed.
        assert "action" in str(exc), exc
        OUTCOMES["action", "refused"] += 1
        return
    assert np.all(np.isfinite(obs)) and math.isfinite(reward)
    assert a.size == 1 and np.isfinite(a).all()
    if terminated or truncated:
        env.reset(seed=0)
    OUTCOMES["action", "ok"] += 1


@pytest.mark.parametrize(
    "start, needle",
    [
        ({"north_m": 0.0, "east_m": 0.0}, "own.start"),  # land: the chart's SW corner is France
        ({"north_nm": 5000.0, "east_nm": 0.0}, "off the chart"),
    ],
)
def test_scenario_placements_on_a_named_chart_are_checked_on_it(work, start, needle):
    c = chart.load("dover")
    x0, y0 = c.origin_xy_m
    if "north_m" in start:  # a point of land near the south-west corner
        rows, cols = np.nonzero(c.grid)
        start = {"north_m": float(y0 + (rows[0] + 0.5) * c.cell_m),
                 "east_m": float(x0 + (cols[0] + 0.5) * c.cell_m)}  # fmt: skip
        assert c.land_mask_xy(start["east_m"], start["north_m"])
    gx, gy = c.default_goal
    doc = {
        "chart": "dover",
        "own": {"start": start, "goal": {"north_m": gy, "east_m": gx}},
    }
    path = _write(work, toml_dumps(doc))
    with pytest.raises(InputError) as info:
        scenario_chart(load_scenario(path))
    assert str(path) in str(info.value) and needle in str(info.value), info.value


@pytest.mark.parametrize("ext", [".png", ".jpg", ".bmp", ".tiff"])
def test_image_header_sizes_match_what_opencv_decodes(ext):
    import cv2

    from smasv_mj.chart.image import image_size

    img = np.zeros((37, 53), np.uint8)
    img[5:20, 10:30] = 255
    ok, buf = cv2.imencode(ext, img)
    assert ok
    fmt, w, h = image_size(buf.tobytes()[: 1 << 20])
    assert (w, h) == (53, 37), fmt
    assert image_size(b"GIF89a" + bytes(20)) is None


def test_zz_corpus_has_at_least_500_inputs():
    """Runs after both fuzz files (test_fuzz_files sorts first): the whole corpus's size."""
    text, total, complete = corpus_report()
    print("\n" + text)
    if not complete:
        pytest.skip("not every fuzz suite ran in this session: " + text)
    assert total >= 500, text
