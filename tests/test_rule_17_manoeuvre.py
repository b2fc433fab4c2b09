"""The Rule 17(a)(ii) manoeuvre layer (smasv_mj.agents.rule_17_manoeuvre): its turning model
against the simulated hull, its prediction against the CPA of constant velocities, when it
takes the rudder and gives it back, per-ship state, policy-file entries and the command, and
real battery encounters it passes clear where the gated policy alone does not."""

from __future__ import annotations

import math

import numpy as np
import pytest

import smasv_mj
from smasv_mj.agents.checkpoint import CheckpointError, load_policy_file, save_checked
from smasv_mj.agents.open_water import OPEN_WATER_KEY
from smasv_mj.agents.policy import PRETRAINED_PATH, load_policy
from smasv_mj.agents.rule_17_manoeuvre import (
    MANOEUVRE_KEY,
    TURN_LAG_S,
    TURN_RATE_RAD_S,
    TURN_SPEED_RATIO,
    Rule17Manoeuvre,
    manoeuvre_for,
    predicted_closest_range,
)
from smasv_mj.agents.stand_on_gate import main
from smasv_mj.colregs import SAFE_DISTANCE_M, ShipState, cpa
from smasv_mj.evaluation import run_episode
from smasv_mj.evaluation.battery import TASK_OPTIONS, battery_episodes, run_battery
from smasv_mj.evaluation.policies import PolicySource
from smasv_mj.evaluation.scenario_files import without_targets, write_scenario
from smasv_mj.units import kn_to_ms
from tests.test_colregs_teacher import (  # noqa: F401 (_one_torch_thread: autouse fixture)
    KEYS,
    SIZES,
    _one_torch_thread,
    at,
)
from tests.test_colregs_teacher import observation as _observation

U = kn_to_ms(12.0)
NEAR_PORT = at(0.9, -45.0, 90.0, 12.0)  # crossing from port, within 1 nm: Rule 17(a)(ii)
FAR_PORT = at(3.0, -45.0, 90.0, 12.0)  # the same ship far off: the own ship stands on
STBD = at(3.0, 45.0, 270.0, 12.0)  # crossing from starboard: the own ship gives way


def observation(others=()):
    """The teacher tests' observation with open water on every lidar beam (no obstacle)."""
    obs = _observation(others)
    obs[3:27] = 1.0
    return obs


@pytest.fixture()
def layer():
    return Rule17Manoeuvre(KEYS, SIZES)


def test_the_turning_model_is_the_simulated_hulls(tmp_path):
    """Hard over (20 deg, action 1) from 12 kn on the open-sea battery chart."""
    ((_, data),) = battery_episodes(1, 3, types=("head_on",))
    env = smasv_mj.load(
        str(write_scenario(without_targets(data), tmp_path, "turn")), seed=3, **TASK_OPTIONS
    )
    rec = run_episode(env, lambda obs: np.array([1.0]), seed=3, max_steps=300)
    t, psi, u = rec.t_s, np.unwrap(rec.ships["own"][:, 2]), rec.ships["own"][:, 3]
    r = np.gradient(psi, t)
    steady = t > 300.0
    assert np.mean(r[steady]) == pytest.approx(TURN_RATE_RAD_S, rel=0.05)
    assert np.mean(u[steady]) / U == pytest.approx(TURN_SPEED_RATIO, abs=0.02)
    # The yaw rate's approach: 63 % of steady within one to two lags of the rudder order.
    t63 = t[np.argmax(r >= 0.63 * np.mean(r[steady]))]
    assert TURN_LAG_S <= t63 <= 2.0 * TURN_LAG_S


def test_prediction_without_a_turn_is_the_cpa_of_constant_velocities():
    # Beyond the simulated turn, exactly: a ship 10 nm off on a slowly converging course.
    far = at(10.0, 30.0, 190.0, 4.0)
    vx, vy = far.velocity()
    dcpa, tcpa = cpa(ShipState(0.0, 0.0, 0.0, U), far)
    assert tcpa > 600.0
    got = predicted_closest_range([far.north], [far.east], [vx], [vy], U, U, 0.0, [0.0])
    assert got[0] == pytest.approx(dcpa, abs=1e-6)
    me = ShipState(0.0, 0.0, 0.0, U)
    for other in (NEAR_PORT, FAR_PORT, STBD, at(2.0, 10.0, 190.0, 15.0)):
        dcpa, tcpa = cpa(me, other)
        # Own frame: x ahead (north), y to starboard (east); the ship's velocity in m/s.
        vx, vy = other.velocity()
        got = predicted_closest_range([other.north], [other.east], [vx], [vy], U, U, 0.0, [0.0])
        assert tcpa > 0.0
        # Exact past the simulated turn; inside it, 10 s steps: within half a step of closing.
        rel = math.hypot(vx - U, vy)
        assert dcpa - 1e-6 <= got[0] <= math.hypot(dcpa, 5.0 * rel) + 1e-6
    # A ship crossing from port on a collision course, within 1 nm: holding on meets it;
    # turning away to starboard passes it closer the less it turns: 45 deg not clear, 120 deg
    # clear (and a course beside it at equal speed, 90 deg, keeps whatever range it reached).
    vx, vy = NEAR_PORT.velocity()
    straight, a45, a90, a120 = predicted_closest_range(
        [NEAR_PORT.north], [NEAR_PORT.east], [vx], [vy], U, U, 0.0,
        np.radians([0.0, 45.0, 90.0, 120.0]),
    )  # fmt: skip
    assert straight < 0.1 * SAFE_DISTANCE_M
    assert straight < a45 < SAFE_DISTANCE_M and a45 < a90 < a120
    assert a120 > SAFE_DISTANCE_M


def test_the_layer_is_silent_until_rule_17_a_ii_and_then_turns_away_and_holds(layer):
    for obs in (observation(), observation([FAR_PORT]), observation([STBD])):
        assert layer(obs) is None and layer.phase is None
    a = layer(observation([NEAR_PORT]))
    assert layer.phase == "avoid" and layer.plans == 1
    assert a.shape == (1,) and a[0] > 0.5  # to starboard, away from a ship on the port side
    assert layer.course > math.radians(15.0)
    # Held: the next call steers on towards the same course (no new plan).
    again = layer(observation([NEAR_PORT]))
    assert again is not None and layer.plans == 1
    # Another ship the own ship must act for appears: the manoeuvre goes on while its course
    # is predicted to pass every ship clear (a ship crossing from starboard 3 nm off); one it
    # would not (a ship meeting head-on 0.8 nm ahead) hands the rudder back.
    assert layer(observation([NEAR_PORT, STBD])) is not None and layer.phase == "avoid"
    assert layer(observation([NEAR_PORT, at(0.8, 0.0, 180.0, 12.0)])) is None
    assert layer.phase is None
    # The ship the manoeuvre is for is lost from sight: likewise.
    layer(observation([NEAR_PORT]))
    assert layer.phase == "avoid"
    assert layer(observation()) is None and layer.phase is None
    # reset() forgets a manoeuvre; fresh() is another ship's layer with no state.
    layer(observation([NEAR_PORT]))
    other = layer.fresh()
    assert other.phase is None and layer.phase == "avoid"
    layer.reset()
    assert layer.phase is None


def test_an_obstacle_in_the_way_leaves_the_rudder_to_the_policy(layer):
    """Rule 2(b): where the lidar sees every candidate course (or, under way, the bow) blocked
    closer than the clearance, the obstacle-aware policy steers."""
    walled = observation([NEAR_PORT])
    walled[3:27] = 0.1  # every beam: an echo at 0.35 nm
    assert layer(walled) is None and layer.phase is None
    assert layer(observation([NEAR_PORT])) is not None and layer.phase == "avoid"
    bow = observation([NEAR_PORT])
    bow[3] = 0.1  # the beam dead ahead
    assert layer(bow) is None and layer.phase is None


def test_the_layer_reads_one_observation_at_a_time(layer):
    with pytest.raises(ValueError, match="one observation"):
        layer(np.stack([observation(), observation()]))
    with pytest.raises(ValueError, match="numbers"):
        layer(np.zeros(7))
    with pytest.raises(ValueError, match="needs the observation entries"):
        Rule17Manoeuvre(("target", "velocity"), (3, 3))


def _gated_only(tmp_path, autopilot: bool = True):
    """The shipped policy with its gate and without its Rule 17 layer (it ships with both);
    ``autopilot=False``: without its open-water autopilot too (the other stateful piece)."""
    out = tmp_path / f"gated_only_{autopilot}.pt"
    meta = {**load_policy_file(PRETRAINED_PATH), MANOEUVRE_KEY: False}
    save_checked(meta if autopilot else {**meta, OPEN_WATER_KEY: False}, out)
    return out


def _layered_file(tmp_path):
    out = tmp_path / "layered.pt"
    assert main([str(PRETRAINED_PATH), str(out), "--rule-17-manoeuvre"]) == 0
    return out


def test_the_command_writes_the_layer_and_load_policy_applies_it_per_ship(tmp_path, capsys):
    out = _layered_file(tmp_path)
    assert "Rule 17(a)(ii) manoeuvre" in capsys.readouterr().out
    meta = load_policy_file(out)
    assert meta[MANOEUVRE_KEY] is True and meta["stand_on_gate"] is True
    policy = load_policy(out)
    assert isinstance(policy.manoeuvre, Rule17Manoeuvre)
    a = policy(observation([NEAR_PORT]))
    assert policy.manoeuvre.phase == "avoid" and a[0] > 0.5
    # Another ship's copy shares the actor, not the state; reset() ends the manoeuvre.
    other = policy.fresh()
    assert other.actor is policy.actor and other.manoeuvre is not policy.manoeuvre
    assert other.manoeuvre.phase is None
    policy.reset()
    assert policy.manoeuvre.phase is None
    # Without the layer (and the autopilot) the policy is stateless and fresh() is itself.
    plain = load_policy(_gated_only(tmp_path, autopilot=False))
    assert plain.manoeuvre is None and plain.fresh() is plain


@pytest.mark.parametrize(
    "entry, match",
    [
        ({MANOEUVRE_KEY: "yes"}, "must be true or false"),
        ({MANOEUVRE_KEY: True, "obs_sizes": None}, "obs_sizes are missing"),
        ({MANOEUVRE_KEY: True, "obs_sizes": [3, 24, 24, 3, 1, 29]}, "add up to"),
    ],
)
def test_a_damaged_manoeuvre_entry_is_refused_naming_the_file(tmp_path, entry, match):
    meta = {**load_policy_file(PRETRAINED_PATH), **entry}
    bad = tmp_path / "bad.pt"
    save_checked(meta, bad)
    with pytest.raises(CheckpointError, match=match) as info:
        load_policy(bad)
    assert str(bad) in str(info.value)
    with pytest.raises(ValueError, match=match):
        manoeuvre_for(meta)


def test_policy_driven_ships_each_get_their_own_layer(tmp_path):
    out = _layered_file(tmp_path)
    env = smasv_mj.load("multi_ship_3", seed=0, target_policy=str(out))
    env.reset()
    for _ in range(3):
        env.step(np.zeros(1))
    ships = env.task._target_policies
    assert len(ships) >= 2
    layers = [p.manoeuvre for p in ships.values()]
    assert len({id(m) for m in layers}) == len(layers)


def test_battery_encounters_the_gated_policy_passes_too_close_are_passed_clear(tmp_path):
    """Battery seed 3, the first crossing from port and the first ship overtaking: the gated
    shipped policy holds in both and passes one of them under 0.5 nm; with the layer it holds
    exactly as long and passes both at 0.5 nm or more."""
    types = ("crossing_stand_on", "overtaken")
    layered = PolicySource("layered", "layered", load_policy(_layered_file(tmp_path)))
    gated = PolicySource("gated", "gated", load_policy(_gated_only(tmp_path)))
    got = {}
    for src in (gated, layered):
        res = run_battery(src, 1, 3, log=lambda *a: None, types=types)
        got[src.label] = [t for e in res["episodes"] for t in e["targets"]]
    for rows in got.values():
        assert len(rows) == 2 and all(t["stand_on"]["held"] for t in rows)
    assert min(t["cpa_m"] for t in got["gated"]) < SAFE_DISTANCE_M
    assert all(t["cpa_m"] >= SAFE_DISTANCE_M for t in got["layered"])
    for g, w in zip(got["gated"], got["layered"], strict=True):
        assert g["stand_on"]["t_critical_s"] == w["stand_on"]["t_critical_s"]


def test_the_layer_hands_the_gate_the_stand_on_reading_it_read():
    """One teacher reading per step: where the layer leaves the rudder to the policy it passes
    its stand-on reading on to the gate, and that reading is the gate's own (the layer's lidar
    clearance does not change it)."""
    from smasv_mj.agents.stand_on_gate import StandOnGate

    gate, layer = StandOnGate(KEYS, SIZES), Rule17Manoeuvre(KEYS, SIZES)
    walled = observation([FAR_PORT])
    walled[3:27] = 0.1
    for obs in (observation(), observation([FAR_PORT]), observation([STBD]), walled):
        layer.reset()
        assert layer(obs) is None
        assert layer.stand_on == bool(gate.mask(obs)[0])
        assert np.array_equal(gate(obs, stand_on=layer.stand_on), gate(obs))
    assert layer.stand_on is True  # the walled ship far on the port side: stand on
