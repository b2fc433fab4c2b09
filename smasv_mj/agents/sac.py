"""Soft Actor-Critic as in Cui et al. (2023) §3.1 / Table 3 (after Haarnoja et al. 2018).

- twin critics Q1, Q2 (4×256 ReLU each) and their Polyak-averaged targets;
- soft Bellman target B = r + γ (1 − terminated) [min_j Q̄_j(s', a') − α log π(a'|s')],
  a' ~ π(·|s'); truncation is not termination, so time-limit ends bootstrap; with
  ``n_step`` = n, r is the γ-discounted sum of k ≤ n rewards, s' the state k steps on and
  γ (1 − terminated) becomes the sampled discount γ^k (1 − terminated) (off_policy.py);
- actor 2×256 ReLU, tanh-squashed Gaussian, L_π = E[α log π(a|s) − min_j Q_j(s, a)];
- automatic temperature L(α) = E[−α (log π(a|s) + H0)], H0 = −dim(A), optimising log α:
  when the entropy −log π is below H0 the gradient raises α, above H0 it lowers it;
- a replay memory and uniformly random warm-up actions;
- optionally (``crossq``) CrossQ (Bhatt et al. 2024, "CrossQ: Batch normalization in deep
  reinforcement learning for greater sample efficiency and simplicity"): no target critics;
  the critics batch-renormalise their input and hidden layers (networks.StackedBatchRenorm)
  and evaluate (s, a) and (s', a' ~ π(·|s')) in one training-mode pass, so the normalisers'
  statistics cover both and the target B (computed from that pass, gradient stopped) needs
  no Polyak-averaged copy; the actor reads the critics in evaluation mode;
- optionally (``actor_ema`` > 0) a Polyak-averaged copy of the actor that evaluation and the
  policy files use while exploration and learning keep the online actor (Polyak & Juditsky
  1992 iterate averaging): its weights move by ``actor_ema`` toward the online actor's after
  every actor update, which damps the checkpoint-to-checkpoint swing of a deterministic
  policy without touching what is learned;
- optionally (``caps_temporal`` / ``caps_spatial`` > 0) the CAPS smoothness regularisers of
  Mysore et al. (2021), added to the actor loss on the deterministic action μ(s) = tanh(mean):
  λ_T‖μ(s) − μ(s')‖ over each sampled transition and λ_S‖μ(s) − μ(s̃)‖ with
  s̃ ~ N(s, (σ·std_batch)²) per observation dimension: a rudder command that flips sign
  between 2 s decisions is averaged away by the steering gear's rate limit, so a dithering
  policy holds course into an obstacle it has seen.

Speed (CPU): both critics run as one stacked batched-matmul chain (networks.StackedCritic);
the actor loss backpropagates through the critic with the critic's parameters frozen, so no
critic weight gradients are computed there; the target is computed under no_grad; Adam uses
the fused kernel; Polyak averaging lerps in place; losses stay tensors until logged.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import torch

from smasv_mj.agents.common import field, require
from smasv_mj.agents.networks import SquashedGaussianActor, StackedCritic, make_optimizer
from smasv_mj.agents.off_policy import OffPolicyAgent, OffPolicyConfig, polyak_update


@dataclass
class SACConfig(OffPolicyConfig):
    alpha_lr: float = field(3e-4, "learning rate of log α")
    autotune: bool = field(True, "learn α automatically; false: α fixed at alpha")
    alpha: float = field(0.2, "initial (autotune) or fixed temperature α")
    target_entropy: float = field(
        float("nan"), "entropy target H0; NaN means −dim(A), the paper's choice"
    )
    reward_scale: float = field(
        1.0,
        "rewards are multiplied by this before they enter the replay memory (logged returns "
        "stay unscaled); it sets the Q scale against the entropy term α·log π",
    )

    actor_ema: float = field(
        0.0,
        "Polyak coefficient of the averaged actor that evaluation and policy files use: "
        "average ← ema·online + (1−ema)·average per actor update; 0: off (the online actor). "
        "It does not change learning, so a resumed run may switch it (--actor-ema)",
    )

    caps_temporal: float = field(
        0.0, "CAPS weight λ_T on ‖μ(s) − μ(s')‖ in the actor loss (0: off, the paper's SAC)"
    )
    caps_spatial: float = field(
        0.0, "CAPS weight λ_S on ‖μ(s) − μ(s̃)‖, s̃ a noisy copy of s (0: off)"
    )
    caps_sigma: float = field(
        0.05, "CAPS spatial noise σ, a fraction of each observation dimension's batch std"
    )
    bc_weight: float = field(
        0.0,
        "weight of a behaviour-cloning term ‖μ(s) − μ₀(s)‖² towards the actor as it was when "
        "it first learned (a warm start's), scaled by the batch's mean |Q| as in TD3+BC "
        "(Fujimoto & Gu 2021); 0: off, the paper's SAC. The reference is not checkpointed: a "
        "resumed run takes the actor it resumes with",
    )
    teacher_weight: float = field(
        0.0,
        "weight of a term ‖μ(s) − a_T(s)‖² towards the COLREGs teacher's rudder "
        "(smasv_mj.tasks.colregs_teacher) on the replayed states where the Rules ask the own "
        "ship to act, scaled by the batch's mean |Q| as bc_weight is (there bc_weight's term "
        "is off); needs the traffic observation; 0: off, the paper's SAC",
    )
    teacher_13d_17b: bool = field(
        False,
        "the teacher also applies Rule 13(d) (a ship overtaking the own ship stays overtaking "
        "until past the beam, judged on the present heading) and Rule 17(b) (acting as the "
        "stand-on vessel, the alteration with the largest closest CPA); false: the teacher "
        "run 3 was trained with (the shipped pretrained, run 12, used true)",
    )
    teacher_obstacle_m: float = field(
        0.0,
        "the teacher leaves out alterations whose course the lidar sees blocked (ships' own "
        "returns removed) closer than this on the arc the bow sweeps, and is silent where every "
        "one is (ColregsTeacher.obstacle_clearance_m; 926 m, the safe distance, is the value "
        "measured); 0: the teacher ignores the lidar",
    )
    teacher_overtaken_hold: str = field(
        "beam",
        "where the teacher's Rule 13(d) reading (teacher_13d_17b) holds a gaining ship as "
        "overtaking: beam (anywhere abaft the beam; every shipped actor was trained with it) or "
        "rule_13b (only more than 22.5 deg abaft it, so a faster ship crossing from just abaft "
        "the starboard beam is a crossing the own ship gives way to; "
        "smasv_mj.tasks.colregs_teacher.OVERTAKEN_HOLDS, what the shipped file's layers read)",
    )
    teacher_max_alteration_deg: float = field(
        90.0,
        "the teacher's largest alteration, deg (30-180): 90 does not get astern of a faster "
        "ship crossing from near the beam (the shipped layer's give-way plan goes to 180)",
    )
    teacher_late_weight: float = field(
        1.0,
        "factor on teacher_weight's term in the states where the own ship acts as the stand-on "
        "vessel (Rule 17(a)(ii), (b): the give-way vessel has not acted; ColregsTeacher.label's "
        "late mask), the rarest of the teacher's labels; 1: every acting state weighs the same",
    )
    hold_weight: float = field(
        0.0,
        "weight of a term ‖μ(s) − sg(μ(s₀))‖² on the replayed states where the own ship stands "
        "on (Rule 17(a)(i), ColregsTeacher.stand_on), s₀ the same state with the observed ships "
        "left out (ColregsTeacher.without_traffic): keep the course it would steer with no "
        "ship there, what evaluation's stand-on hold reads against the no-target twin; scaled "
        "as bc_weight (there bc_weight's term is off); 0: off, the paper's SAC",
    )
    crossq: bool = field(
        False,
        "CrossQ (Bhatt et al. 2024): batch-renormalised critics and no target networks; the "
        "Bellman target comes from the same critic pass as Q(s, a), over the joined batch "
        "(s, a) ∪ (s', a' ~ π), in training mode (tau unused); the actor reads the critic in "
        "evaluation mode. The paper pairs it with adam_beta1 = 0.5, learning rates 1e-3 and "
        "policy_frequency = 3; false: the paper's SAC",
    )
    crossq_warmup: int = field(
        100_000,
        "CrossQ: critic updates of plain batch normalisation before batch renormalisation's "
        "corrections (r_max 3, d_max 5) start",
    )
    crossq_momentum: float = field(
        0.01, "CrossQ: each batch's weight in the normalisers' running mean and variance"
    )
    actor_delay: int = field(
        0,
        "critic-only updates before the actor and α learn (0: none, the paper's SAC); a "
        "warm-started actor (RunConfig.init_policy) keeps its skill while the new critic learns",
    )

    def validate(self) -> None:
        super().validate()
        for name in ("caps_temporal", "caps_spatial"):
            require(getattr(self, name) >= 0, f"{name} must be >= 0, got {getattr(self, name)}")
        require(self.caps_sigma > 0, f"caps_sigma must be > 0, got {self.caps_sigma}")
        require(
            self.n_step == 1 or self.caps_temporal == 0,
            "caps_temporal needs n_step = 1: its ‖μ(s) − μ(s')‖ is over one step, and with "
            f"n_step = {self.n_step} the replayed s' is up to n_step steps on",
        )
        require(self.actor_delay >= 0, f"actor_delay must be >= 0, got {self.actor_delay}")
        require(self.bc_weight >= 0, f"bc_weight must be >= 0, got {self.bc_weight}")
        require(self.teacher_weight >= 0, f"teacher_weight must be >= 0, got {self.teacher_weight}")
        require(self.hold_weight >= 0, f"hold_weight must be >= 0, got {self.hold_weight}")
        require(
            self.teacher_late_weight >= 1,
            f"teacher_late_weight must be >= 1, got {self.teacher_late_weight}",
        )
        require(
            self.teacher_late_weight == 1 or self.teacher_weight > 0,
            "teacher_late_weight weighs teacher_weight's term: it needs teacher_weight > 0",
        )
        require(
            self.teacher_obstacle_m >= 0,
            f"teacher_obstacle_m must be >= 0, got {self.teacher_obstacle_m}",
        )
        from smasv_mj.tasks.colregs_teacher import OVERTAKEN_HOLDS

        require(
            self.teacher_overtaken_hold in OVERTAKEN_HOLDS,
            f"teacher_overtaken_hold must be one of {list(OVERTAKEN_HOLDS)}, "
            f"got {self.teacher_overtaken_hold!r}",
        )
        require(
            30.0 <= self.teacher_max_alteration_deg <= 180.0,
            "teacher_max_alteration_deg must be in [30, 180], got "
            f"{self.teacher_max_alteration_deg}",
        )
        require(0.0 <= self.actor_ema <= 1.0, f"actor_ema must be in [0, 1], got {self.actor_ema}")
        require(self.crossq_warmup >= 0, f"crossq_warmup must be >= 0, got {self.crossq_warmup}")
        require(
            0.0 < self.crossq_momentum <= 1.0,
            f"crossq_momentum must be in (0, 1], got {self.crossq_momentum}",
        )
        for name in ("alpha_lr", "alpha"):
            require(getattr(self, name) > 0, f"{name} must be > 0, got {getattr(self, name)}")


class SAC(OffPolicyAgent):
    name = "sac"

    def __init__(self, obs_dim, act_dim, config: SACConfig, device, seed: int):
        super().__init__(obs_dim, act_dim, config, device, seed)
        c = config
        self.actor = SquashedGaussianActor(obs_dim, act_dim, tuple(c.actor_hidden)).to(device)
        renorm = {"momentum": c.crossq_momentum, "warmup": c.crossq_warmup}
        self.critic = StackedCritic(
            obs_dim, act_dim, tuple(c.critic_hidden), n=2, batch_renorm=c.crossq, renorm=renorm
        ).to(device)
        self.critic_target = None  # CrossQ keeps none
        if not c.crossq:
            self.critic_target = StackedCritic(obs_dim, act_dim, tuple(c.critic_hidden), n=2)
            self.critic_target.to(device).load_state_dict(self.critic.state_dict())
            self.critic_target.requires_grad_(False)
        kw = {"momentum": c.rmsprop_momentum, "beta1": c.adam_beta1}
        self.q_opt = make_optimizer(self.critic.parameters(), c.optimizer, c.q_lr, **kw)
        self.actor_opt = make_optimizer(self.actor.parameters(), c.optimizer, c.policy_lr, **kw)
        self.target_entropy = (
            -float(act_dim) if np.isnan(c.target_entropy) else float(c.target_entropy)
        )
        self.log_alpha = torch.nn.Parameter(
            torch.tensor(float(np.log(c.alpha)), device=device), requires_grad=c.autotune
        )
        self.alpha_opt = make_optimizer([self.log_alpha], c.optimizer, c.alpha_lr, **kw)
        self._online = list(self.critic.parameters())
        self._target = [] if c.crossq else list(self.critic_target.parameters())
        # The actor-side losses of the last actor update, reported again by the critic-only
        # updates in between (policy_frequency > 1).
        self._actor_losses: dict[str, torch.Tensor] | None = None
        self._caps_on = c.caps_temporal > 0 or c.caps_spatial > 0
        self._zero = torch.zeros((), device=device)
        self.actor_ref = None  # bc_weight's reference actor
        # teacher_weight's and hold_weight's ColregsTeacher (.label, .without_traffic)
        self.teacher = None
        self.actor_avg = None
        if c.actor_ema > 0:
            self.actor_avg = copy.deepcopy(self.actor).requires_grad_(False)
            self._avg = list(self.actor_avg.parameters())
            self._actor_params = list(self.actor.parameters())

    # --- acting -----------------------------------------------------------------------------
    def policy_module(self):
        """The actor that evaluation and policy files use: the average when kept."""
        return self.actor if self.actor_avg is None else self.actor_avg

    def _explore(self, obs):
        with torch.inference_mode():
            a, _ = self.actor.sample(self._obs_tensor(obs), self.gen)
        return a[0].cpu().numpy()

    # --- learning ---------------------------------------------------------------------------
    def update(self, obs, act, rew, next_obs, discount) -> dict[str, torch.Tensor]:
        """One SAC update on a batch (``discount`` = γ^k (1 − terminated), the replay memory's);
        returns its detached losses by name."""
        c = self.config
        alpha = self.log_alpha.detach().exp()

        with torch.no_grad():
            next_a, next_logp = self.actor.sample(next_obs, self.gen)
        if c.crossq:  # one pass over (s, a) ∪ (s', a'): the normalisers see both
            both = self.critic(torch.cat([obs, next_obs]), torch.cat([act, next_a]))
            q, q_next = both.split(obs.shape[0], dim=1)
            with torch.no_grad():
                target = rew + discount * (q_next.min(0).values - alpha * next_logp)
        else:
            with torch.no_grad():
                q_next = self.critic_target(next_obs, next_a).min(0).values - alpha * next_logp
                target = rew + discount * q_next
            q = self.critic(obs, act)  # (2, batch)
        qf_loss = 0.5 * (q - target).pow(2).mean(1)  # (2,) the paper's ½(Q − B)²
        self.q_opt.zero_grad(set_to_none=True)
        qf_loss.sum().backward()
        self.q_opt.step()

        self.updates += 1
        if self.updates <= c.actor_delay:
            pass  # critic only (warm start)
        elif self.updates % c.policy_frequency == 0 or self.updates == c.actor_delay + 1:
            # (the first actor update comes at once, also after a warm start's critic-only
            # updates; a resumed run keeps the cadence it had)
            self._actor_losses = self._update_actor_and_alpha(obs, next_obs, alpha)

        if not c.crossq:
            polyak_update(self._target, self._online, c.tau)

        qf_loss = qf_loss.detach()
        return {
            "losses/qf1": qf_loss[0],
            "losses/qf2": qf_loss[1],
            **(self._actor_losses or {}),
            "losses/alpha_value": alpha,
            "losses/qf_values": q[0].detach().mean(),
        }

    def _update_actor_and_alpha(self, obs, next_obs, alpha) -> dict[str, torch.Tensor]:
        c = self.config
        # Freeze the critic: the actor loss needs ∂Q/∂a only, not ∂Q/∂ω.
        self.critic.requires_grad_(False)
        if c.crossq:  # the normalisers: running statistics, not updated by this pass
            self.critic.eval()
        a, logp = self.actor.sample(obs, self.gen)
        q_pi = self.critic(obs, a).min(0).values
        if c.crossq:
            self.critic.train()
        actor_loss = (alpha * logp - q_pi).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        bc = self._bc_terms(obs, q_pi.detach().abs().mean())
        if self._caps_on:
            smoothness = self._smoothness(obs, next_obs)
            (actor_loss + smoothness + bc).backward()
        elif c.bc_weight > 0 or c.teacher_weight > 0 or c.hold_weight > 0:
            smoothness = self._zero
            (actor_loss + bc).backward()
        else:  # the paper's SAC: nothing added on the hot path
            smoothness = self._zero
            actor_loss.backward()
        self.actor_opt.step()
        self.critic.requires_grad_(True)
        if self.actor_avg is not None:
            polyak_update(self._avg, self._actor_params, c.actor_ema)

        logp = logp.detach()
        if c.autotune:
            alpha_loss = -(self.log_alpha.exp() * (logp + self.target_entropy)).mean()
            self.alpha_opt.zero_grad(set_to_none=True)
            alpha_loss.backward()
            self.alpha_opt.step()
        else:
            alpha_loss = self._zero
        return {
            "losses/actor": actor_loss.detach(),
            "losses/alpha": alpha_loss.detach(),
            "losses/entropy": -logp.mean(),
            "losses/smoothness": smoothness.detach(),
            "losses/bc": bc.detach(),
        }

    def _bc_terms(self, obs: torch.Tensor, q_scale: torch.Tensor) -> torch.Tensor:
        """bc_weight's term towards the reference actor, teacher_weight's towards the teacher
        and hold_weight's towards the actor's own action with no ship in sight, each
        ``weight · mean|Q| · mean ‖μ(s) − reference‖²`` over its own states (the teacher's
        where it acts, the hold term's where the own ship stands on, the reference actor's
        elsewhere); zero when all three are 0."""
        c = self.config
        if c.bc_weight <= 0 and c.teacher_weight <= 0 and c.hold_weight <= 0:
            return self._zero
        if (c.teacher_weight > 0 or c.hold_weight > 0) and self.teacher is None:
            raise RuntimeError(
                "teacher_weight or hold_weight > 0 needs agent.teacher (the runner sets it)"
            )
        mu = self.actor.deterministic(obs)
        taken = torch.zeros(obs.shape[0], device=obs.device)  # states another term covers
        out = self._zero
        obs_np = None if self.teacher is None else obs.detach().cpu().numpy()
        if obs_np is not None:  # one reading of the batch serves both terms
            a_t, mask, stand_on, late = self.teacher.label(obs_np)
        if c.teacher_weight > 0:
            acts = torch.from_numpy(mask.astype(np.float32)).to(obs.device)
            a_t = torch.from_numpy(a_t.astype(np.float32)).to(obs.device)
            gap = (mu - a_t).pow(2).sum(-1)
            # The late states weigh teacher_late_weight times; the mean stays over the acting
            # states, so the others weigh what they did without the factor.
            w = acts * (
                1.0
                + (c.teacher_late_weight - 1.0)
                * torch.from_numpy(late.astype(np.float32)).to(obs.device)
            )
            out = out + c.teacher_weight * q_scale * (gap * w).sum() / acts.sum().clamp(min=1)
            taken = torch.maximum(taken, acts)
        if c.hold_weight > 0:
            if stand_on.any():
                rows = np.flatnonzero(stand_on)
                free = self.teacher.without_traffic(obs_np[rows])
                with torch.no_grad():
                    target = self.actor.deterministic(
                        torch.from_numpy(free.astype(np.float32)).to(obs.device)
                    )
                idx = torch.from_numpy(rows).to(obs.device)
                gap = (mu[idx] - target).pow(2).sum(-1)
                out = out + c.hold_weight * q_scale * gap.mean()
                taken[idx] = 1.0
        if c.bc_weight > 0:
            if self.actor_ref is None:  # the actor as it starts to learn
                self.actor_ref = copy.deepcopy(self.actor).requires_grad_(False)
            with torch.no_grad():
                mu_ref = self.actor_ref.deterministic(obs)
            gap = (mu - mu_ref).pow(2).sum(-1)
            keep = 1.0 - taken
            out = out + c.bc_weight * q_scale * (gap * keep).sum() / keep.sum().clamp(min=1)
        return out

    def _smoothness(self, obs: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
        """The CAPS term λ_T‖μ(s) − μ(s')‖ + λ_S‖μ(s) − μ(s̃)‖, one batched actor pass over
        s and whichever of s', s̃ its weights use (zero when both weights are 0)."""
        c = self.config
        batches = [obs]
        if c.caps_temporal > 0:
            batches.append(next_obs)
        if c.caps_spatial > 0:
            noise = torch.randn(obs.shape, generator=self.gen, device=obs.device)
            batches.append(obs + noise * (c.caps_sigma * obs.std(0, keepdim=True)))
        mu, *others = self.actor.deterministic(torch.cat(batches)).chunk(len(batches))

        def dist(a, b):  # Euclidean, with a gradient at a == b
            return ((a - b).pow(2).sum(-1) + 1e-12).sqrt().mean()

        weights = [w for w in (c.caps_temporal, c.caps_spatial) if w > 0]
        return sum((w * dist(mu, o) for w, o in zip(weights, others, strict=True)), self._zero)

    # --- checkpoint -------------------------------------------------------------------------
    def _modules(self):
        modules = {
            "actor": self.actor,
            "critic": self.critic,
            "critic_target": self.critic_target,
            "q_opt": self.q_opt,
            "actor_opt": self.actor_opt,
            "alpha_opt": self.alpha_opt,
        }
        return {k: m for k, m in modules.items() if m is not None}

    def _extra_state(self):
        extra = {**super()._extra_state(), "log_alpha": self.log_alpha.detach().cpu()}
        if self.actor_avg is not None:
            extra["actor_avg"] = self.actor_avg.state_dict()
        return extra

    def _load_extra_state(self, state):
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
        super()._load_extra_state(state)
        if self.actor_avg is not None:
            # A run that kept no average (or a resume that switches it on) starts it at the
            # online actor.
            self.actor_avg.load_state_dict(state.get("actor_avg", self.actor.state_dict()))

    def policy_state(self, online: bool = False):
        """The evaluated actor (the average when kept), or with ``online`` the learning one."""
        actor = self.actor if online else self.policy_module()
        return {
            "kind": "squashed_gaussian",
            "hidden": list(self.config.actor_hidden),
            "state_dict": {k: v.detach().cpu() for k, v in actor.state_dict().items()},
        }
