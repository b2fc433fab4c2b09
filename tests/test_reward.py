"""The paper's reward terms (pure maths): each rewards what the paper's prose says it does."""

import math

import pytest

from smasv_mj.tasks import reward as rw
from smasv_mj.units import nm_to_m

W = rw.RewardWeights()


def test_goal_term_pays_progress_and_charges_retreat():
    assert rw.goal_term(W, 1000.0, 990.0) == pytest.approx(100.0)  # 10 m closer x lambda_g 10
    assert rw.goal_term(W, 1000.0, 1010.0) == pytest.approx(-100.0)
    assert rw.goal_term(W, 500.0, 500.0) == 0.0


def test_yaw_term_changes_sign_at_t_r_and_decays_with_distance():
    near, far = 100.0, nm_to_m(3.0)
    assert rw.yaw_term(W, 0.0, near) > 0
    assert rw.yaw_term(W, W.t_r - 0.01, near) > 0
    assert rw.yaw_term(W, W.t_r + 0.01, near) < 0
    assert rw.yaw_term(W, -math.pi, near) < 0
    # symmetric in the sign of the error, wraps angles
    assert rw.yaw_term(W, 0.3, near) == pytest.approx(rw.yaw_term(W, -0.3, near))
    assert rw.yaw_term(W, 0.3 + 2 * math.pi, near) == pytest.approx(rw.yaw_term(W, 0.3, near))
    assert abs(rw.yaw_term(W, 0.0, far)) < abs(rw.yaw_term(W, 0.0, near))
    assert rw.yaw_term(W, 0.0, 0.0) == pytest.approx(W.lambda_a * W.t_r)


def test_terminal_term():
    assert rw.terminal_term(W, reached=True, collided=False) == 2000.0
    assert rw.terminal_term(W, reached=False, collided=True) == -1000.0
    assert rw.terminal_term(W, reached=False, collided=False) == 0.0


@pytest.mark.parametrize(
    "nearest_nm, expected",
    [(0.1, -5.0), (0.49, -5.0), (0.51, -1.0), (3.49, -1.0), (3.5, 0.0), (5.0, 0.0)],
)
def test_obstacle_term_bands(nearest_nm, expected):
    assert rw.obstacle_term(W, nm_to_m(nearest_nm)) == expected


def test_bad_weights_raise():
    with pytest.raises(ValueError, match="lambda_g"):
        rw.RewardWeights(lambda_g=float("nan"))
    with pytest.raises(ValueError, match="safe_distance_m"):
        rw.RewardWeights(safe_distance_m=nm_to_m(4.0))


def test_clearance_term_is_off_in_the_papers_weights_and_grows_as_the_gap_closes():
    assert rw.clearance_term(W, 0.0) == 0.0  # the paper's reward has no such term
    w = rw.RewardWeights(clearance=-100.0, clearance_distance_m=400.0)
    assert rw.clearance_term(w, 0.0) == pytest.approx(-100.0)
    assert rw.clearance_term(w, 200.0) == pytest.approx(-25.0)
    assert rw.clearance_term(w, 400.0) == 0.0 and rw.clearance_term(w, 5000.0) == 0.0
    assert rw.clearance_term(w, -3.0) == pytest.approx(-100.0)  # touching reads zero gap
    values = [rw.clearance_term(w, g) for g in (0.0, 50.0, 100.0, 300.0, 399.0)]
    assert values == sorted(values) and len(set(values)) == len(values)


def test_clearance_weights_are_checked():
    with pytest.raises(ValueError, match="clearance must be <= 0"):
        rw.RewardWeights(clearance=5.0)
    with pytest.raises(ValueError, match="clearance_distance_m"):
        rw.RewardWeights(clearance=-1.0, clearance_distance_m=0.0)
