"""Networks shared by the agents: plain MLPs, the tanh-squashed Gaussian actor, and a stack of
critics that runs as one batched matmul chain.

The critic stack is the main CPU speed-up over Stable-Baselines3: SB3 runs the two critics as
two ``nn.Sequential`` modules, i.e. two chains of small matmuls with their own Python and
dispatch overhead. Here each layer holds the weights of all critics in one ``(n, in, out)``
tensor and ``torch.baddbmm`` evaluates every critic in a single call, forward and backward.
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F

LOG_STD_MIN = -5.0
LOG_STD_MAX = 2.0


def mlp(in_dim: int, hidden: tuple[int, ...], out_dim: int) -> nn.Sequential:
    """ReLU MLP: ``in_dim -> hidden... -> out_dim`` (no activation on the output)."""
    layers: list[nn.Module] = []
    last = in_dim
    for width in hidden:
        layers += [nn.Linear(last, width), nn.ReLU()]
        last = width
    layers.append(nn.Linear(last, out_dim))
    return nn.Sequential(*layers)


class StackedLinear(nn.Module):
    """``n`` independent linear layers evaluated with one ``baddbmm``.

    Initialised exactly like ``n`` separate ``nn.Linear`` layers (Kaiming-uniform weights,
    uniform bias in ±1/sqrt(fan_in)), so the stack is a drop-in for a list of critics.
    """

    def __init__(self, n: int, in_dim: int, out_dim: int):
        super().__init__()
        self.weight = nn.Parameter(torch.empty(n, in_dim, out_dim))
        self.bias = nn.Parameter(torch.empty(n, 1, out_dim))
        bound = 1.0 / math.sqrt(in_dim)
        # nn.Linear's kaiming_uniform_(a=sqrt(5)) reduces to U(-1/sqrt(fan_in), 1/sqrt(fan_in)).
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # x: (n, batch, in) -> (n, batch, out)
        return torch.baddbmm(self.bias, x, self.weight)


class StackedBatchRenorm(nn.Module):
    """Batch renormalisation (Ioffe 2017) of ``n`` stacked layers' features, ``(n, batch, f)``,
    each critic with its own statistics and affine parameters: CrossQ's critic normaliser.

    Training mode normalises by the batch's mean and standard deviation; once
    ``warmup`` training batches have been seen, the result is corrected towards the running
    statistics, ``x̂ = (x − μ_B)/σ_B · r + d`` with ``r = clip(σ_B/σ, 1/r_max, r_max)`` and
    ``d = clip((μ_B − μ)/σ, −d_max, d_max)`` held constant in the gradient (before then ``r = 1``,
    ``d = 0``: plain batch normalisation while the running statistics settle). Evaluation mode
    uses the running statistics only. ``momentum`` is each batch's weight in them.
    """

    def __init__(
        self,
        n: int,
        features: int,
        *,
        momentum: float = 0.01,
        warmup: int = 100_000,
        r_max: float = 3.0,
        d_max: float = 5.0,
        eps: float = 1e-3,
    ):
        super().__init__()
        self.momentum, self.warmup, self.r_max, self.d_max, self.eps = (
            momentum, warmup, r_max, d_max, eps
        )  # fmt: skip
        self.weight = nn.Parameter(torch.ones(n, 1, features))
        self.bias = nn.Parameter(torch.zeros(n, 1, features))
        self.register_buffer("running_mean", torch.zeros(n, 1, features))
        self.register_buffer("running_var", torch.ones(n, 1, features))
        self.register_buffer("steps", torch.zeros((), dtype=torch.long))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.training:
            x_hat = (x - self.running_mean) * torch.rsqrt(self.running_var + self.eps)
            return x_hat * self.weight + self.bias
        # Two passes, not torch.var_mean: its reduction over the middle dimension is ~15x
        # slower on CPU (3.3 ms against 0.2 ms for (2, 512, 256), torch 2.13).
        mean = x.mean(1, keepdim=True)
        var = (x - mean).square().mean(1, keepdim=True)
        inv_std = torch.rsqrt(var + self.eps)
        # y = ((x − μ_B)/σ_B · r + d) · w + b, as one multiply-add over x: x · scale + shift.
        scale = inv_std * self.weight
        shift = self.bias - mean * scale
        if int(self.steps) >= self.warmup:
            with torch.no_grad():
                inv_run = torch.rsqrt(self.running_var + self.eps)
                r = (inv_run / inv_std).clamp(1.0 / self.r_max, self.r_max)
                d = ((mean - self.running_mean) * inv_run).clamp(-self.d_max, self.d_max)
            scale, shift = scale * r, shift * r + d * self.weight + self.bias * (1.0 - r)
        with torch.no_grad():
            self.running_mean.lerp_(mean.detach(), self.momentum)
            self.running_var.lerp_(var.detach(), self.momentum)
            self.steps += 1
        return torch.addcmul(shift, x, scale)


class StackedCritic(nn.Module):
    """``n`` Q networks ``Q_i(s, a)``, each a ReLU MLP, run as one batched chain.

    ``forward(obs, act)`` returns ``(n, batch)``. With ``batch_renorm`` (CrossQ, Bhatt et al.
    2024) the input and every hidden layer's pre-activation are batch-renormalised
    (:class:`StackedBatchRenorm`, its keyword arguments in ``renorm``): the critic then has
    train (batch statistics) and eval (running statistics) modes.
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden: tuple[int, ...],
        n: int = 2,
        *,
        batch_renorm: bool = False,
        renorm: dict | None = None,
    ):
        super().__init__()
        self.n = n
        dims = (obs_dim + act_dim, *hidden, 1)
        self.layers = nn.ModuleList(
            StackedLinear(n, dims[i], dims[i + 1]) for i in range(len(dims) - 1)
        )
        self.norms = (
            nn.ModuleList(StackedBatchRenorm(n, w, **(renorm or {})) for w in dims[:-1])
            if batch_renorm
            else None
        )

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        x = torch.cat([obs, act], dim=-1)
        # Every critic reads the same input: a stride-0 expand, no copy.
        x = x.unsqueeze(0).expand(self.n, -1, -1)
        if self.norms is not None:
            h = self.layers[0](self.norms[0](x))
            for layer, norm in zip(self.layers[1:], self.norms[1:], strict=True):
                h = layer(F.relu(norm(h)))
            return h.squeeze(-1)
        h = self.layers[0](x)
        for layer in self.layers[1:]:
            h = layer(F.relu_(h))  # in place: baddbmm's backward does not need its output
        return h.squeeze(-1)


class SquashedGaussianActor(nn.Module):
    """π(a|s): a Gaussian squashed by tanh into [-1, 1], with the exact log-prob correction
    log π(a|s) = log N(u; μ, σ) − Σ log(1 − tanh²(u)), written in the numerically stable form
    2·(log 2 − u − softplus(−2u)).
    """

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...]):
        super().__init__()
        self.trunk = mlp(obs_dim, hidden[:-1], hidden[-1]) if hidden else None
        width = hidden[-1] if hidden else obs_dim
        self.mean = nn.Linear(width, act_dim)
        self.log_std = nn.Linear(width, act_dim)

    def _features(self, obs: torch.Tensor) -> torch.Tensor:
        return F.relu(self.trunk(obs)) if self.trunk is not None else obs

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Returns (mean, log_std) of the pre-squash Gaussian."""
        h = self._features(obs)
        log_std = self.log_std(h).clamp(LOG_STD_MIN, LOG_STD_MAX)
        return self.mean(h), log_std

    def sample(
        self, obs: torch.Tensor, generator: torch.Generator | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Reparameterised sample a = tanh(μ + σ ε) and its log-probability (batch,)."""
        mean, log_std = self(obs)
        std = log_std.exp()
        eps = torch.randn(mean.shape, generator=generator, device=mean.device, dtype=mean.dtype)
        u = mean + std * eps
        # log N(u; μ, σ) with (u − μ)/σ = ε exactly.
        log_prob = (-0.5 * eps.pow(2) - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
        log_prob = log_prob - (2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u))).sum(-1)
        return torch.tanh(u), log_prob

    def deterministic(self, obs: torch.Tensor) -> torch.Tensor:
        """The mode used for evaluation: tanh(μ)."""
        return torch.tanh(self(obs)[0])


class DeterministicActor(nn.Module):
    """μ(s) = tanh(MLP(s)), for DDPG."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...]):
        super().__init__()
        self.net = mlp(obs_dim, hidden, act_dim)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.net(obs))

    def deterministic(self, obs: torch.Tensor) -> torch.Tensor:
        return self(obs)


class GaussianActor(nn.Module):
    """Unsquashed diagonal Gaussian with a state-independent log σ (the PPO / A2C choice);
    actions are clipped to [-1, 1] by the environment side, as in SB3 and CleanRL."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...], tanh: bool = False):
        super().__init__()
        self.net = mlp(obs_dim, hidden, act_dim)
        if tanh:  # CleanRL's PPO uses tanh hidden units; keep ReLU default as the paper does
            for i, m in enumerate(self.net):
                if isinstance(m, nn.ReLU):
                    self.net[i] = nn.Tanh()
        self.log_std = nn.Parameter(torch.zeros(act_dim))

    def dist(self, obs: torch.Tensor) -> torch.distributions.Normal:
        return torch.distributions.Normal(
            self.net(obs), self.log_std.exp().expand(obs.shape[0], -1)
        )

    def sample(self, obs: torch.Tensor, generator: torch.Generator | None = None):
        """(raw action, its log-probability); the caller clips the action for the env."""
        dist = self.dist(obs)
        eps = torch.randn(dist.loc.shape, generator=generator, device=obs.device)
        a = dist.loc + dist.scale * eps
        return a, dist.log_prob(a).sum(-1)

    def deterministic(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs).clamp(-1.0, 1.0)


def make_optimizer(
    params, name: str, lr: float, momentum: float = 0.9, beta1: float = 0.9
) -> torch.optim.Optimizer:
    """Adam (β1 = ``beta1``; fused kernel where the device supports it) or RMSprop with
    momentum (the paper)."""
    params = list(params)
    if name == "adam":
        betas = (beta1, 0.999)
        try:
            return torch.optim.Adam(params, lr=lr, betas=betas, fused=True)
        except (RuntimeError, TypeError):  # old torch or a device without the fused kernel
            return torch.optim.Adam(params, lr=lr, betas=betas, foreach=True)
    if name == "rmsprop":
        return torch.optim.RMSprop(params, lr=lr, momentum=momentum, foreach=True)
    raise ValueError(f"unknown optimizer {name!r}: expected 'adam' or 'rmsprop'")
