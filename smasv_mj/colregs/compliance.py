"""COLREGs compliance score for one finished two-ship encounter (Rules 8, 13-17).

The score follows the structure of Woerner's protocol evaluation (Woerner 2016, MIT PhD thesis
"Multi-contact protocol-constrained collision avoidance for autonomous marine vehicles";
Woerner, Benjamin, Novitzky & Leonard 2019, "Quantifying protocol evaluation for autonomous
collision avoidance", Autonomous Robots 43): an encounter is entered when risk first appears,
each rule gives *penalties* ``P in [0, 1]`` for a behaviour that breaks it, and a rule score is
``S = S_safety * prod(1 - gamma_i * P_i)``. Minne (2017, NTNU MSc thesis "Automatic testing of
collision avoidance for ships") and Hagen et al. (NTNU; the evaluator of the NTNU colav
simulator, published as "Safety and COLREG evaluation for marine collision avoidance
algorithms", Ocean Engineering 2023) turned these into piecewise-linear penalties with named
thresholds; we take their structure and their weights ``gamma`` and rescale their distances
(tuned for small craft: preferred/minimum/near-miss/collision 190/100/50/30 m) to our hull
and the paper's 0.5 nm safe distance. Every threshold is a field of :class:`ComplianceParams`.

Definitions, over the recorded series ``k = 0..N-1``:

* ``k0``: first sample with risk of collision (:func:`~smasv_mj.colregs.geometry.collision_risk`);
  the encounter is classified there and held (as :class:`~smasv_mj.colregs.EncounterTracker`).
  No risk ever: encounter NONE and ``score = S_safety``.
* ``kc``: sample of minimum range after ``k0`` (the realised CPA); ``r_sep`` its range.
* ``dchi_k = wrap(psi_k - psi_k0)`` own course change (positive = starboard);
  ``du_k = u_k/u_k0 - 1``.
* manoeuvre start ``km``: first ``k`` in ``[k0, kc]`` with ``|dchi_k| >= dchi_md`` or
  ``|du_k| >= du_md`` (minimum detectable change, 2 deg / 20 %).

Safety (Minne 2017; weights of the NTNU evaluator), with ``r_pref > r_min > r_nm > r_col``::

    S_safety = 1                                                      r_sep >= r_pref
             = 1 - g_min (r_pref - r)/(r_pref - r_min)                r_min <= r_sep < r_pref
             = 1 - g_min - g_nm (r_min - r)/(r_min - r_nm)            r_nm  <= r_sep < r_min
             = 1 - g_min - g_nm - g_col (r_nm - r)/(r_nm - r_col)     r_col <= r_sep < r_nm
             = 0                                                      r_sep < r_col

Give-way vessel (HEAD_ON, OVERTAKING, CROSSING_GIVE_WAY; Rules 8, 13, 14, 15, 16):

* delay (Rules 8(a) "ample time", 16 "early"): with range ``r_m`` and predicted TCPA ``t_m`` at
  ``km``, ``P_delay = min(ramp(r_m; r_early, r_late), ramp(t_m; t_early, t_late))`` where
  ``ramp(x; a, b) = clip((a - x)/(a - b), 0, 1)``: no penalty if the manoeuvre started at least
  ``r_early`` away *or* ``t_early`` before CPA, full penalty at ``r_late`` and ``t_late``. No
  manoeuvre at all: ``P_delay = 1``.
* apparent (Rule 8(b) "large enough to be readily apparent"; 30 deg as in the NTNU
  evaluator): ``P_na = min(ramp(max|dchi|; dchi_app, dchi_md), ramp(max(-du); du_app, du_md))``.
* direction (Rule 14(a) starboard in head-on; Rule 15 + good seamanship starboard in crossing
  give-way): with the largest port excursion ``chi_p = max(0, -min dchi)`` over ``[k0, kc]``,
  ``P_dir = clip((chi_p - dchi_md)/(chi_port_lim - dchi_md), 0, 1)`` (a 10 deg port excursion is
  fully wrong). Not applied to overtaking, which may pass either side.
* passing: head-on (Rule 14 "pass on the port side of the other"): ``P_pass = max(0, sin beta_c)``
  with ``beta_c`` the target's relative bearing at ``kc`` (1 when it passes abeam to starboard);
  crossing give-way (Rule 15 "avoid crossing ahead"): ``P_pass = 1`` if own ship crosses the
  target's heading line ahead of it after ``k0``, else 0.

``S_give_way = S_safety (1 - g_delay P_delay)(1 - g_na P_na)(1 - g_dir P_dir)(1 - g_pass P_pass)``

Stand-on vessel (CROSSING_STAND_ON, OVERTAKEN; Rule 17): action is *permitted* from the first
sample where range <= ``r_stand_on_act`` or TCPA <= ``t_stand_on_act`` (Rule 17(a)(ii), close
quarters); before that own ship shall keep course and speed (17(a)(i)):

* ``P_so_course = clip((max|dchi| - dchi_md)/(dchi_app - dchi_md), 0, 1)`` over samples before
  action is permitted; ``P_so_speed`` likewise with ``|du|``, ``du_md``, ``du_app``;
* ``P_so_port`` (Rule 17(c), crossing only: do not turn to port for a vessel on own port side):
  as ``P_dir`` over ``[k0, kc]``.

``S_stand_on = S_safety (1 - g_so_chi P_so_course)(1 - g_so_u P_so_speed)(1 - g_so_port P_so_port)``
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from smasv_mj.colregs.encounter import Encounter, Role, encounter_geometry, role
from smasv_mj.colregs.geometry import (
    RADAR_RANGE_M,
    RISK_HORIZON_S,
    SAFE_DISTANCE_M,
    ShipState,
)
from smasv_mj.hydro import paper_hull
from smasv_mj.units import deg_to_rad, nm_to_m


@dataclass(frozen=True)
class ComplianceParams:
    """Thresholds and weights of the compliance score (SI units, radians)."""

    safe_distance_m: float = SAFE_DISTANCE_M
    """Risk gate: DCPA below this is a risk of collision (paper S1, 0.5 nm)."""
    horizon_s: float = RISK_HORIZON_S
    max_range_m: float = RADAR_RANGE_M
    r_pref_m: float = SAFE_DISTANCE_M
    """Preferred passing distance: no safety penalty beyond it (paper S1)."""
    r_min_m: float = nm_to_m(0.25)
    r_nm_m: float = nm_to_m(0.1)
    """Near miss: 185 m, 1.6 hull lengths between centres."""
    r_col_m: float = paper_hull().length_m
    """Collision: centres one hull length apart."""
    g_min: float = 0.2
    g_nm: float = 0.3
    g_col: float = 0.5
    r_early_m: float = nm_to_m(2.0)
    r_late_m: float = nm_to_m(1.0)
    t_early_s: float = 600.0
    t_late_s: float = 240.0
    dchi_md: float = deg_to_rad(2.0)
    """Minimum detectable course change."""
    dchi_app: float = deg_to_rad(30.0)
    """Readily apparent course change (Rule 8(b))."""
    du_md: float = 0.2
    """Minimum detectable relative speed change."""
    du_app: float = 0.5
    """Readily apparent relative speed reduction."""
    chi_port_lim: float = deg_to_rad(10.0)
    """Port excursion counted as a full port manoeuvre (NTNU evaluator's 10 deg)."""
    r_stand_on_act_m: float = nm_to_m(1.0)
    t_stand_on_act_s: float = 240.0
    g_delay: float = 0.5
    g_na: float = 0.5
    g_dir: float = 0.4
    g_pass_head_on: float = 0.6
    g_pass_crossing: float = 0.5
    g_so_chi: float = 0.5
    g_so_u: float = 0.5
    g_so_port: float = 0.5


@dataclass(frozen=True)
class ComplianceScore:
    """Score of one encounter: ``score`` in [0, 1] and the parts it is made of."""

    encounter: Encounter
    role: Role
    score: float
    safety: float
    penalties: dict[str, float] = field(default_factory=dict)
    facts: dict[str, float | None] = field(default_factory=dict)


def _as_array(states) -> np.ndarray:
    if isinstance(states, np.ndarray):
        arr = np.asarray(states, dtype=float)
    else:
        arr = np.array([[s.north, s.east, s.heading, s.speed] for s in states], dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 4:
        raise ValueError(
            "states must be ShipStates or an (N, 4) array of north, east, heading, speed"
        )
    return arr


def _ramp(x: float, a: float, b: float) -> float:
    """0 at x >= a, 1 at x <= b, linear between (a > b)."""
    return float(np.clip((a - x) / (a - b), 0.0, 1.0))


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def safety_score(r_sep_m: float, p: ComplianceParams = ComplianceParams()) -> float:
    """Minne's piecewise-linear safety score of a passing distance (see module docstring)."""
    r = r_sep_m
    if r >= p.r_pref_m:
        return 1.0
    if r >= p.r_min_m:
        return 1.0 - p.g_min * (p.r_pref_m - r) / (p.r_pref_m - p.r_min_m)
    if r >= p.r_nm_m:
        return 1.0 - p.g_min - p.g_nm * (p.r_min_m - r) / (p.r_min_m - p.r_nm_m)
    if r >= p.r_col_m:
        return 1.0 - p.g_min - p.g_nm - p.g_col * (p.r_nm_m - r) / (p.r_nm_m - p.r_col_m)
    return 0.0


def score_encounter(
    t_s: Sequence[float] | np.ndarray,
    own: Sequence[ShipState] | np.ndarray,
    target: Sequence[ShipState] | np.ndarray,
    *,
    encounter: Encounter | None = None,
    params: ComplianceParams = ComplianceParams(),
) -> ComplianceScore:
    """Score own ship's conduct in one recorded encounter with one target.

    Args:
        t_s: sample times, s, increasing, shape (N,).
        own, target: states at those times (ShipStates or (N, 4) arrays of north, east,
            heading, speed).
        encounter: override the encounter type (default: classified when risk first appears).
        params: thresholds and weights.
    """
    p = params
    t = np.asarray(t_s, dtype=float)
    o = _as_array(own)
    g = _as_array(target)
    if not (len(t) == len(o) == len(g)) or len(t) < 2:
        raise ValueError("t_s, own and target need the same length, at least 2 samples")

    dn, de = g[:, 0] - o[:, 0], g[:, 1] - o[:, 1]
    rng = np.hypot(dn, de)
    von, voe = o[:, 3] * np.cos(o[:, 2]), o[:, 3] * np.sin(o[:, 2])
    vtn, vte = g[:, 3] * np.cos(g[:, 2]), g[:, 3] * np.sin(g[:, 2])
    vn, ve = vtn - von, vte - voe
    v2 = vn * vn + ve * ve
    moving = v2 > 1e-12
    tcpa = np.where(moving, -(dn * vn + de * ve) / np.where(moving, v2, 1.0), 0.0)
    dcpa = np.hypot(dn + vn * tcpa, de + ve * tcpa)
    risk = (rng <= p.max_range_m) & (
        (rng < p.safe_distance_m)
        | ((dcpa < p.safe_distance_m) & (tcpa >= 0.0) & (tcpa <= p.horizon_s))
    )

    r_sep_all = float(rng.min())
    k_risk = np.flatnonzero(risk)
    facts: dict[str, float | None] = {"min_range_m": r_sep_all}
    if k_risk.size == 0 and encounter is None:
        s = safety_score(r_sep_all, p)
        return ComplianceScore(Encounter.NONE, Role.NONE, s, s, {}, facts)
    k0 = int(k_risk[0]) if k_risk.size else 0

    def state(arr, k):
        return ShipState(*(float(x) for x in arr[k]))

    if encounter is None:
        encounter = encounter_geometry(state(o, k0), state(g, k0))
    own_role = role(encounter)
    kc = k0 + int(np.argmin(rng[k0:]))
    r_sep = float(rng[kc])
    s_safety = safety_score(r_sep, p)

    win = slice(k0, kc + 1)
    dchi = _wrap(o[win, 2] - o[k0, 2])
    u0 = max(o[k0, 3], 1e-9)
    du = o[win, 3] / u0 - 1.0
    changed = (np.abs(dchi) >= p.dchi_md) | (np.abs(du) >= p.du_md)
    km = k0 + int(np.argmax(changed)) if changed.any() else None
    chi_port = max(0.0, float(-dchi.min()))
    p_port = float(np.clip((chi_port - p.dchi_md) / (p.chi_port_lim - p.dchi_md), 0.0, 1.0))
    facts.update(
        t_detect_s=float(t[k0]),
        range_at_detect_m=float(rng[k0]),
        t_cpa_s=float(t[kc]),
        separation_m=r_sep,
        t_manoeuvre_s=None if km is None else float(t[km]),
        range_at_manoeuvre_m=None if km is None else float(rng[km]),
        tcpa_at_manoeuvre_s=None if km is None else float(tcpa[km]),
        max_starboard_change_rad=max(0.0, float(dchi.max())),
        max_port_change_rad=chi_port,
    )

    penalties: dict[str, float] = {}
    if own_role is Role.GIVE_WAY:
        if km is None:
            p_delay = 1.0
        else:
            p_delay = min(
                _ramp(float(rng[km]), p.r_early_m, p.r_late_m),
                _ramp(float(tcpa[km]), p.t_early_s, p.t_late_s),
            )
        p_na = min(
            _ramp(float(np.abs(dchi).max()), p.dchi_app, p.dchi_md),
            _ramp(float(max(0.0, -du.min())), p.du_app, p.du_md),
        )
        penalties.update(delay=p_delay, non_apparent=p_na)
        factor = (1.0 - p.g_delay * p_delay) * (1.0 - p.g_na * p_na)
        if encounter in (Encounter.HEAD_ON, Encounter.CROSSING_GIVE_WAY):
            penalties["port_turn"] = p_port
            factor *= 1.0 - p.g_dir * p_port
        if encounter is Encounter.HEAD_ON:
            beta_c = math.atan2(de[kc], dn[kc]) - o[kc, 2]
            p_pass = max(0.0, math.sin(beta_c))
            penalties["starboard_passing"] = p_pass
            factor *= 1.0 - p.g_pass_head_on * p_pass
        elif encounter is Encounter.CROSSING_GIVE_WAY:
            p_pass = 1.0 if _crossed_ahead(o[k0:], g[k0:]) else 0.0
            penalties["crossed_ahead"] = p_pass
            factor *= 1.0 - p.g_pass_crossing * p_pass
    elif own_role is Role.STAND_ON:
        permitted = (rng[win] <= p.r_stand_on_act_m) | (tcpa[win] <= p.t_stand_on_act_s)
        n_before = int(np.argmax(permitted)) if permitted.any() else len(dchi)
        if n_before > 0:
            early_chi = float(np.abs(dchi[:n_before]).max())
            early_u = float(np.abs(du[:n_before]).max())
        else:
            early_chi = early_u = 0.0
        p_chi = float(np.clip((early_chi - p.dchi_md) / (p.dchi_app - p.dchi_md), 0.0, 1.0))
        p_u = float(np.clip((early_u - p.du_md) / (p.du_app - p.du_md), 0.0, 1.0))
        penalties.update(stand_on_course=p_chi, stand_on_speed=p_u)
        factor = (1.0 - p.g_so_chi * p_chi) * (1.0 - p.g_so_u * p_u)
        if encounter is Encounter.CROSSING_STAND_ON:
            penalties["port_turn"] = p_port
            factor *= 1.0 - p.g_so_port * p_port
        facts["t_action_permitted_s"] = float(t[k0 + n_before]) if n_before < len(dchi) else None
    else:
        factor = 1.0
    score = float(np.clip(s_safety * factor, 0.0, 1.0))
    return ComplianceScore(encounter, own_role, score, s_safety, penalties, facts)


def _crossed_ahead(o: np.ndarray, g: np.ndarray) -> bool:
    """Whether own ship crosses the target's heading line ahead of the target."""
    rn, re = o[:, 0] - g[:, 0], o[:, 1] - g[:, 1]
    ch, sh = np.cos(g[:, 2]), np.sin(g[:, 2])
    along = rn * ch + re * sh
    cross = -rn * sh + re * ch
    flips = np.flatnonzero(np.sign(cross[1:]) * np.sign(cross[:-1]) < 0)
    return bool(np.any(along[flips] > 0.0) or np.any(along[flips + 1] > 0.0))
