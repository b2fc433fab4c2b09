"""Per target ship of a recorded episode: the realised CPA, the encounter and its score.

For every target ship of an :class:`~smasv_mj.evaluation.EpisodeRecord`, over the samples where
both ships were in the scene:

* ``cpa_m``, ``t_cpa_s``: the smallest centre-to-centre range and when it happened;
* ``detected``: the encounter an :class:`~smasv_mj.colregs.EncounterTracker` holds first on the
  recorded states (Rule 13(d) persistence), when (``detected_at_s``) and at what range;
* ``score``: :func:`smasv_mj.colregs.score_encounter` over the same samples (``None`` with
  fewer than two samples): encounter and role classified when risk first appears, the
  compliance score in [0, 1], its safety part and its penalties.

The scenario's label of the target (what the file says the encounter is) is kept beside it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from smasv_mj.tasks.world import OWN_SHIP


@dataclass(frozen=True)
class TargetEncounter:
    """The own ship against one target ship over one episode (SI units)."""

    target: str
    label: str
    samples: int
    cpa_m: float
    t_cpa_s: float
    detected: str  # Encounter value ("none" if risk never appeared)
    detected_at_s: float | None
    detected_range_m: float | None
    score: object | None = field(default=None, repr=False)  # colregs.ComplianceScore

    @property
    def encounter(self) -> str:
        """The scored encounter (classified when risk first appears), or "none"."""
        return "none" if self.score is None else self.score.encounter.value

    @property
    def role(self) -> str:
        return "none" if self.score is None else self.score.role.value

    @property
    def compliance(self) -> float | None:
        return None if self.score is None else float(self.score.score)

    def as_dict(self) -> dict:
        sc = self.score
        out = {
            "target": self.target,
            "label": self.label,
            "samples": self.samples,
            "cpa_m": self.cpa_m,
            "t_cpa_s": self.t_cpa_s,
            "encounter_detected": self.detected,
            "detected_at_s": self.detected_at_s,
            "detected_at_range_m": self.detected_range_m,
            "scored_encounter": self.encounter,
            "role": self.role,
            "compliance": self.compliance,
        }
        if sc is not None:
            out["safety"] = float(sc.safety)
            out["penalties"] = {k: float(v) for k, v in sc.penalties.items()}
            out["facts"] = {
                k: (None if v is None else float(v)) for k, v in sc.facts.items() if k != "role"
            }
        return out


def encounter_with(rec, target: str) -> TargetEncounter:
    """The own ship's encounter with ``target`` in ``rec`` (see the module docstring)."""
    from smasv_mj.colregs import Encounter, EncounterTracker, ShipState, score_encounter

    own_name = OWN_SHIP
    mask = rec.sailing_or_last(target) & rec.sailing_or_last(own_name)
    t = rec.t_s[mask]
    own = rec.ships[own_name][mask]
    tgt = rec.ships[target][mask]
    label = getattr(rec, "target_labels", {}).get(target, "")
    if len(t) == 0:
        return TargetEncounter(target, label, 0, math.inf, math.nan, "none", None, None)
    rng = np.hypot(tgt[:, 0] - own[:, 0], tgt[:, 1] - own[:, 1])
    kc = int(np.argmin(rng))
    tracker = EncounterTracker()
    detected = None
    for k in range(len(t)):
        o, g = ShipState(*(float(v) for v in own[k])), ShipState(*(float(v) for v in tgt[k]))
        enc = tracker.update(o, g, float(t[k]))
        if enc is not Encounter.NONE:
            detected = (enc.value, float(t[k]), float(rng[k]))
            break
    score = score_encounter(t, own, tgt) if len(t) >= 2 else None
    return TargetEncounter(
        target=target,
        label=label,
        samples=int(len(t)),
        cpa_m=float(rng[kc]),
        t_cpa_s=float(t[kc]),
        detected=detected[0] if detected else "none",
        detected_at_s=detected[1] if detected else None,
        detected_range_m=detected[2] if detected else None,
        score=score,
    )


def target_encounters(rec) -> list[TargetEncounter]:
    """One :class:`TargetEncounter` per target ship of ``rec``, in the record's ship order."""
    return [encounter_with(rec, name) for name in rec.ships if name != OWN_SHIP]
