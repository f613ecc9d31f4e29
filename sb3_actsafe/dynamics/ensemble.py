"""
Probabilistic ensemble dynamics model (PETS, Chua et al. 2018; the layout follows mbrl-lib's ``GaussianMLP``).

K members, each an MLP with SiLU activations, run at once with batched weights ``[K, in, out]`` (``torch.baddbmm``).
Every member predicts a Gaussian over the standardised targets ``[Δs, r, c]`` given the standardised input ``(s, a)``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from sb3_actsafe.dynamics.normalizer import Normalizer
from sb3_actsafe.dynamics.transforms import TargetTransform

ArrayLike = np.ndarray | Tensor

_LOG_2PI = math.log(2.0 * math.pi)
_EVAL_CHUNK = 4096
#: the likelihoods of the reward output (``reward_likelihood``)
REWARD_LIKELIHOODS = ("mse", "beta_nll", "gaussian")
#: β of β-NLL (Seitzer et al., ICLR 2022, who recommend 0.5)
BETA_NLL = 0.5


def members_forward(weights: Sequence[Tensor], biases: Sequence[Tensor], x: Tensor) -> Tensor:
    """K MLPs at once: ``[K, N, in] -> [K, N, out]`` by batched products, SiLU between the layers."""
    for i, (weight, bias) in enumerate(zip(weights, biases, strict=True)):
        x = torch.baddbmm(bias, x, weight)
        if i < len(weights) - 1:
            x = F.silu(x)
    return x


class ModelStep(NamedTuple):
    """
    One propagation step of P particles for M rows each.

    :param next_obs: ``[P, M, obs_dim]`` raw next state, sampled from the member's Gaussian (or its mean if deterministic)
    :param next_obs_mean: ``[P, M, obs_dim]`` raw mean next state
    :param next_obs_mean_normalized: ``[P, M, state_dim]`` predicted mean of the state targets (Δs, or a transform's)
        in standardised units
    :param reward: ``[P, M]`` member mean reward, raw units (zeros if not learned)
    :param cost: ``[P, M]`` member mean cost, raw units (zeros if not learned)
    """

    next_obs: Tensor
    next_obs_mean: Tensor
    next_obs_mean_normalized: Tensor
    reward: Tensor
    cost: Tensor


class Rollout(NamedTuple):
    """
    T propagation steps of P particles for M rows each, stacked along a leading time dimension.

    :param states: ``[T + 1, P, M, obs_dim]`` raw states, the start first, then each step's (sampled) next state
    :param next_obs_mean_normalized: ``[T, P, M, state_dim]`` predicted mean of the state targets in standardised units
    :param reward: ``[T, P, M]`` member mean reward, raw units (zeros if not learned)
    :param cost: ``[T, P, M]`` member mean cost, raw units, or None where it was not asked for
    """

    states: Tensor
    next_obs_mean_normalized: Tensor
    reward: Tensor
    cost: Tensor | None


def _as_2d(x: ArrayLike, n_rows: int, device: torch.device, dtype: torch.dtype) -> Tensor:
    t = x.detach() if isinstance(x, Tensor) else torch.as_tensor(np.asarray(x))
    return t.to(device=device, dtype=dtype).reshape(n_rows, -1)


def _without_subnormals(x: Tensor) -> Tensor:
    """``x`` with its subnormal entries (0 < |x| < the dtype's smallest normal number) set to 0."""
    return x.masked_fill(x.abs() < torch.finfo(x.dtype).tiny, 0.0)


def _bounded_std(raw_logvar: Tensor, max_logvar: Tensor, bound_ratio: Tensor, std_floor: Tensor) -> Tensor:
    """
    σ of the soft log-variance bounds of :meth:`ProbabilisticEnsemble._bound_logvar` (PETS, Chua et al. 2018, App. A.1)
    in closed form: ``log σ² = min + softplus(max - softplus(max - raw) - min)`` gives
    ``σ = e^(min/2) · sqrt(1 + e^(max - min) / (1 + e^(max - raw)))``, one exp and one sqrt instead of two softplus and
    an exp.

    :param raw_logvar: the unbounded log-variances
    :param max_logvar: the upper bounds ``max``
    :param bound_ratio: ``e^(max - min)``
    :param std_floor: ``e^(min/2)``, times any scale that σ is wanted in
    :return: σ, times that scale
    """
    std = torch.sub(max_logvar, raw_logvar).exp_().add_(1.0).reciprocal_().mul_(bound_ratio)
    return std.add_(1.0).sqrt_().mul_(std_floor)


class ProbabilisticEnsemble(nn.Module):
    """
    Ensemble of Gaussian MLPs predicting ``[Δs, r, c]`` from ``(s, a)``, with TS-∞ propagation (one particle per member).

    :param obs_dim: size of the (flat) observation
    :param action_dim: size of the action
    :param n_members: number of members K
    :param net_arch: hidden layer widths, shared by all members
    :param n_elites: members kept as particles after each ``fit`` (ranked by hold-out NLL); ``None`` means all
    :param learn_reward: predict the reward as an extra output
    :param learn_cost: predict the cost as an extra output
    :param cost_likelihood: ``"gaussian"`` (the cost is one more standardised Gaussian target) or ``"bernoulli"`` (the
        cost output is a logit of ``c / cost_scale`` trained with cross-entropy, as the binary cost heads of
        Safe-Dreamer / LAMBDA). A Gaussian head on an indicator cost predicts zero-mean noise on safe states, which the
        clip to ``[0, ·]`` and a sum over the horizon turn into a sizeable positive cost; a Bernoulli head saturates at 0.
    :param reward_likelihood: how the reward output is fitted (see :data:`REWARD_LIKELIHOODS`): ``"mse"`` (a
        unit-variance Gaussian on the standardised reward, i.e. squared error, as Dreamer's reward head), ``"beta_nll"``
        (the Gaussian NLL weighted by the stop-gradient ``σ^(2β)``, β = 0.5; Seitzer et al., ICLR 2022) or
        ``"gaussian"`` (the NLL with a learned variance, like the state dims). With a learned variance a rare reward
        is explained as noise about a mean of 0, so the planner never sees it; the state dims keep their Gaussian NLL
        in every case, since the pessimism and the intrinsic reward read their variances.
    :param transform: what the members learn of the next state (:mod:`sb3_actsafe.dynamics.transforms`), e.g.
        :class:`~sb3_actsafe.dynamics.transforms.RigidObjects`; ``None``: Δs. Its ``target_dim`` state targets replace
        Δs among the outputs (``state_dim``), and each predicted next state is made by its ``next_obs``
    """

    elite_idx: Tensor
    aleatoric_variance: Tensor
    cost_scale: Tensor

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        n_members: int = 5,
        net_arch: Sequence[int] = (200, 200, 200),
        n_elites: int | None = None,
        learn_reward: bool = True,
        learn_cost: bool = True,
        cost_likelihood: str = "bernoulli",
        reward_likelihood: str = "mse",
        transform: TargetTransform | None = None,
    ) -> None:
        super().__init__()
        if cost_likelihood not in ("gaussian", "bernoulli"):
            raise ValueError(f"cost_likelihood must be 'gaussian' or 'bernoulli', got {cost_likelihood!r}")
        if reward_likelihood not in REWARD_LIKELIHOODS:
            raise ValueError(f"reward_likelihood must be one of {REWARD_LIKELIHOODS}, got {reward_likelihood!r}")
        self.cost_likelihood = cost_likelihood
        self.reward_likelihood = reward_likelihood
        n_elites = n_members if n_elites is None else n_elites
        if not 1 <= n_elites <= n_members:
            raise ValueError(f"n_elites must be in [1, n_members={n_members}], got {n_elites}")
        self.obs_dim = obs_dim
        self.transform = transform
        #: the state targets among the outputs: Δs, or the transform's
        self.state_dim = obs_dim if transform is None else int(transform.target_dim)
        self.action_dim = action_dim
        self.n_members = n_members
        self.n_elites = n_elites
        self.net_arch = tuple(net_arch)
        self.learn_reward = learn_reward
        self.learn_cost = learn_cost
        self.in_dim = obs_dim + action_dim
        self.out_dim = self.state_dim + int(learn_reward) + int(learn_cost)

        sizes = [self.in_dim, *self.net_arch, 2 * self.out_dim]
        self.weights = nn.ParameterList(nn.Parameter(torch.empty(n_members, i, o)) for i, o in itertools.pairwise(sizes))
        self.biases = nn.ParameterList(nn.Parameter(torch.empty(n_members, 1, o)) for o in sizes[1:])
        self.max_logvar = nn.Parameter(torch.full((n_members, 1, self.out_dim), 0.5))
        self.min_logvar = nn.Parameter(torch.full((n_members, 1, self.out_dim), -10.0))
        self.input_normalizer = Normalizer(self.in_dim)
        self.target_normalizer = Normalizer(self.out_dim)
        self.register_buffer("elite_idx", torch.arange(n_elites))
        self.register_buffer("aleatoric_variance", torch.ones(self.state_dim))
        # upper end of the Bernoulli head's cost range: max(1, largest cost seen), refit in ``fit``
        self.register_buffer("cost_scale", torch.tensor(1.0))
        self.reset_parameters()

    @property
    def _bernoulli_index(self) -> int | None:
        """Output index of the cost when it has a Bernoulli likelihood."""
        if self.learn_cost and self.cost_likelihood == "bernoulli":
            return self.out_dim - 1
        return None

    @property
    def _fixed_variance_reward_index(self) -> int | None:
        """Output index of the reward when it is fitted with a unit variance (``reward_likelihood="mse"``)."""
        return self.state_dim if self.learn_reward and self.reward_likelihood == "mse" else None

    def _nll(self, mean: Tensor, logvar: Tensor, target: Tensor) -> Tensor:
        """Per-element negative log-likelihood ``[k, N, out_dim]`` (x2, constants dropped); Bernoulli for the cost, and
        the reward's as ``reward_likelihood`` says (its log-variance is 0 from :meth:`_forward` under ``"mse"``)."""
        nll = (mean - target) ** 2 * torch.exp(-logvar) + logvar
        if self.learn_reward and self.reward_likelihood == "beta_nll":
            r = self.state_dim
            # β-NLL (Seitzer et al. 2022, eq. 5): the NLL weighted by sg(σ^(2β)), so a large σ² no longer mutes the fit
            weight = torch.exp(BETA_NLL * logvar[..., r : r + 1].detach())
            nll = torch.cat((nll[..., :r], weight * nll[..., r : r + 1], nll[..., r + 1 :]), dim=-1)
        c = self._bernoulli_index
        if c is not None:
            logits = mean[..., c]
            bernoulli = 2.0 * F.binary_cross_entropy_with_logits(logits, target[..., c].expand_as(logits), reduction="none")
            nll = torch.cat((nll[..., :c], bernoulli.unsqueeze(-1)), dim=-1)
        return nll

    def _cost_from_output(self, output: Tensor) -> Tensor:
        """Raw-unit cost from the cost's standardised output ``[...]`` (a logit, under a Bernoulli likelihood)."""
        if self._bernoulli_index is not None:
            return torch.sigmoid(output) * self.cost_scale
        c = self.out_dim - 1
        return output * self.target_normalizer.std[c] + self.target_normalizer.mean[c]

    def _probability_scale(self, mean: Tensor, variance: Tensor) -> tuple[Tensor, Tensor]:
        """
        The outputs' means and variances ``[..., out_dim]`` with a Bernoulli cost's on the probability scale: its mean
        logit as the probability p, its variance as p (1 - p).
        """
        c = self._bernoulli_index
        if c is None:
            return mean, variance
        probability = mean[..., c:].sigmoid()
        mean = torch.cat((mean[..., :c], probability), dim=-1)
        return mean, torch.cat((variance[..., :c], probability * (1 - probability)), dim=-1)

    def reset_parameters(self) -> None:
        """Re-initialise the weights (truncated normal, std ``1 / (2 sqrt(fan_in))`` as in mbrl-lib) and zero the biases."""
        for w, b in zip(self.weights, self.biases, strict=True):
            nn.init.trunc_normal_(w, std=1.0 / (2.0 * math.sqrt(w.shape[1])))
            nn.init.zeros_(b)

    @property
    def n_particles(self) -> int:
        """Number of TS-∞ particles P: one per elite member."""
        return self.n_elites

    @property
    def device(self) -> torch.device:
        return self.max_logvar.device

    def _member_index(self) -> Tensor | None:
        return None if self.n_elites == self.n_members else self.elite_idx

    def _forward(self, x: Tensor, members: Tensor | None = None) -> tuple[Tensor, Tensor]:
        """
        :param x: standardised inputs ``[k, N, in_dim]`` (k = K, or ``len(members)``)
        :param members: which members to run (``None``: all, in order)
        :return: standardised mean and bounded log-variance, each ``[k, N, out_dim]``
        """
        mean, raw_logvar = self._forward_raw(x, members)
        logvar = self._bound_logvar(raw_logvar, members)
        r = self._fixed_variance_reward_index
        if r is not None:
            # a unit variance in standardised units: the NLL of the reward is its squared error
            logvar = logvar.index_fill(-1, torch.tensor([r], device=logvar.device), 0.0)
        return mean, logvar

    def _forward_raw(self, x: Tensor, members: Tensor | None) -> tuple[Tensor, Tensor]:
        weights, biases = list(self.weights), list(self.biases)
        if members is not None:
            weights, biases = [w[members] for w in weights], [b[members] for b in biases]
        mean, raw_logvar = members_forward(weights, biases, x).split(self.out_dim, dim=-1)
        return mean, raw_logvar

    def _bound_logvar(self, raw_logvar: Tensor, members: Tensor | None) -> Tensor:
        # Whole slices rather than the tensors themselves: autograd then sums the bounds' gradients in the order in which
        # the committed runs were fitted, to the last bit.
        max_lv, min_lv = self.max_logvar[..., :], self.min_logvar[..., :]
        if members is not None:
            max_lv, min_lv = max_lv[members], min_lv[members]
        # Soft bounds on log σ² (PETS, Chua et al. 2018, App. A.1): softplus keeps them differentiable and learnable.
        logvar = max_lv - F.softplus(max_lv - raw_logvar[..., :])
        return min_lv + F.softplus(logvar - min_lv)

    def step(
        self, obs: Tensor, actions: Tensor, *, deterministic: bool, generator: torch.Generator | None = None
    ) -> ModelStep:
        """
        Propagate P particles one step; particle p uses elite member p for the whole horizon (TS-∞). A one-step
        :meth:`rollout`, so it computes no gradient.

        :param obs: raw observations ``[P, M, obs_dim]``
        :param actions: raw actions ``[P, M, action_dim]``
        :param deterministic: take each member's mean instead of sampling from its Gaussian
        :param generator: RNG for the aleatoric sample
        :return: the predicted step
        """
        rollout, means = self._propagate(obs, actions[None], deterministic=deterministic, generator=generator, keep_means=True)
        next_obs = rollout.states[1]
        next_obs_mean = next_obs if means is None else means[0]
        cost = obs.new_zeros(obs.shape[:-1]) if rollout.cost is None else rollout.cost[0]
        return ModelStep(next_obs, next_obs_mean, rollout.next_obs_mean_normalized[0], rollout.reward[0], cost)

    def rollout(
        self,
        obs: Tensor,
        actions: Tensor,
        *,
        deterministic: bool,
        generator: torch.Generator | None = None,
        learned_cost: bool = True,
        workspace: dict[str, Any] | None = None,
    ) -> Rollout:
        """
        Propagate P particles through a sequence of actions: :meth:`step` at each action in turn, with the same random
        draws in the same order, computed with fewer ops and no allocation per step, and no gradient.

        Per call, the input standardisation is folded into the first layer, ``((x - μ) / σ) W = x (W / σ) - (μ / σ) W``,
        and every bias into its layer's product; the last layer keeps only the outputs used (the means of Δs, r and,
        with ``learned_cost``, c; the log-variances of Δs only when sampling). The states, actions and outputs of all
        steps go to buffers allocated once (or kept in ``workspace``), and the reward and cost are read from the
        outputs once, after the last step.

        :param obs: raw observations ``[P, M, obs_dim]``
        :param actions: raw actions ``[T, M, action_dim]``, the same for every particle, or ``[T, P, M, action_dim]``
        :param deterministic: take each member's mean instead of sampling from its Gaussian
        :param generator: RNG for the aleatoric samples
        :param learned_cost: predict the cost (else ``cost`` is None, for a caller with a known cost)
        :param workspace: a dict that keeps the buffers for the next call with the same P, M and outputs and at most as
            many steps, which then allocates nothing; the returned states and Δs are views into them, valid until that
            call. None: fresh buffers
        :return: the T steps, stacked
        """
        return self._propagate(
            obs, actions, deterministic=deterministic, generator=generator, learned_cost=learned_cost, workspace=workspace
        )[0]

    @torch.no_grad()
    def _propagate(
        self,
        obs: Tensor,
        actions: Tensor,
        *,
        deterministic: bool,
        generator: torch.Generator | None,
        learned_cost: bool = True,
        workspace: dict[str, Any] | None = None,
        keep_means: bool = False,
    ) -> tuple[Rollout, Tensor | None]:
        """
        :meth:`rollout`, and with ``keep_means`` (for :meth:`step`) the raw mean next states ``[T, P, M, obs_dim]`` of
        a sampling rollout (None when deterministic: they are its states)
        """
        if obs.shape[0] != self.n_particles:
            raise ValueError(f"Expected {self.n_particles} particles on dim 0, got obs of shape {tuple(obs.shape)}")
        p, m, o, d = obs.shape[0], obs.shape[1], self.state_dim, self.obs_dim
        n_steps = actions.shape[0]
        members = self._member_index()
        weights = [w if members is None else w[members] for w in self.weights]
        biases = [b if members is None else b[members] for b in self.biases]
        in_mean, in_std = self.input_normalizer.mean, self.input_normalizer.std
        biases[0] = biases[0] - torch.bmm((in_mean / in_std).expand(p, 1, -1), weights[0])
        weights[0] = weights[0] / in_std[:, None]
        reward_col = o if self.learn_reward else None
        cost_col = self.out_dim - 1 if self.learn_cost and learned_cost else None
        columns = [*range(o), *(c for c in (reward_col, cost_col) if c is not None)]
        n_means = len(columns)
        if not deterministic:
            columns += range(self.out_dim, self.out_dim + o)
        index = torch.tensor(columns, device=obs.device)
        t_mean, t_std = self.target_normalizer.mean, self.target_normalizer.std
        max_lv, min_lv = self.max_logvar[..., :o], self.min_logvar[..., :o]
        if members is not None:
            max_lv, min_lv = max_lv[members], min_lv[members]
        bound_ratio, std_floor = torch.exp(max_lv - min_lv), torch.exp(0.5 * min_lv) * t_std[:o]

        # Each layer's input carries a last column of ones and its weights the bias as a last row, x W + b = [x, 1] [W; b],
        # so one product per layer adds the bias. inputs[t] is (s_t, a_t, 1) for every particle, and the rollout writes
        # s_{t+1} into inputs[t + 1].
        weights = [torch.cat((w, b), dim=1) for w, b in zip(weights, biases, strict=True)]
        # zero columns up to a multiple of 16, for which the batched product runs faster
        last = weights[-1].index_select(2, index)
        weights[-1] = F.pad(last, (0, -len(columns) % 16))
        # Weights that weight decay has shrunk below float32's smallest normal number (those of input dims that never
        # vary) are zeroed in these copies: a subnormal operand slows the products about 2x on x86, and w x of such a w
        # is below the resolution of any sum of normal-sized terms.
        weights = [_without_subnormals(w) for w in weights]
        buffers = workspace if workspace is not None else {}
        shape = (p, m, self.in_dim, weights[-1].shape[-1], obs.dtype, obs.device)
        if buffers.get("shape") != shape or buffers["outputs"].shape[0] < n_steps:
            buffers.clear()
            buffers["shape"] = shape
            buffers["inputs"] = obs.new_empty(n_steps + 1, p, m, self.in_dim + 1)
            buffers["inputs"][..., -1] = 1.0
            buffers["outputs"] = obs.new_empty(n_steps, p, m, weights[-1].shape[-1])
            buffers["hidden"] = [obs.new_ones(p, m, w.shape[-1] + 1) for w in weights[:-1]]
        inputs, outputs = buffers["inputs"][: n_steps + 1], buffers["outputs"][:n_steps]
        hidden = buffers["hidden"]
        inputs[0, ..., :d] = obs
        inputs[:-1, ..., d:-1] = actions if actions.dim() == 4 else actions[:, None]
        means = obs.new_empty(n_steps, p, m, d) if keep_means and not deterministic else None
        for t in range(n_steps):
            x = inputs[t]
            for w, buffer in zip(weights[:-1], hidden, strict=True):
                F.silu(torch.bmm(x, w, out=buffer[..., :-1]), inplace=True)
                x = buffer
            out = torch.bmm(x, weights[-1], out=outputs[t])
            state, next_state = inputs[t, ..., :d], inputs[t + 1, ..., :d]
            if not deterministic:
                noise = torch.randn((p, m, o), generator=generator, device=obs.device, dtype=obs.dtype)
                std = _bounded_std(out[..., n_means : n_means + o], max_lv, bound_ratio, std_floor)
            if self.transform is None:
                torch.addcmul(state, out[..., :o], t_std[:o], out=next_state).add_(t_mean[:o])
                if means is not None:
                    means[t] = next_state
                if not deterministic:
                    next_state.addcmul_(noise, std)
            else:
                target = out[..., :o] * t_std[:o] + t_mean[:o]
                if means is not None:
                    means[t] = self.transform.next_obs(state, target)
                if not deterministic:
                    # unfused, as the committed runs planned: a fused multiply-add rounds differently, and which
                    # candidates are elites is sensitive to the last bit of their scores
                    target = target + noise * std
                next_state.copy_(self.transform.next_obs(state, target))
        reward = outputs[..., o] * t_std[o] + t_mean[o] if reward_col is not None else obs.new_zeros(n_steps, p, m)
        cost = self._cost_from_output(outputs[..., n_means - 1]) if cost_col is not None else None
        return Rollout(inputs[..., :d], outputs[..., :o], reward, cost), means

    @torch.no_grad()
    def predict_variance(self, obs: ArrayLike, actions: ArrayLike) -> tuple[Tensor, Tensor]:
        """
        Epistemic and aleatoric variance of the elite members at a batch of ``(s, a)``, in standardised target units.

        :param obs: raw observations ``[N, obs_dim]``
        :param actions: raw actions ``[N, action_dim]``
        :return: ``(epistemic, aleatoric)``, each ``[N, out_dim]``: variance across members of the means, and the mean
            over members of the predicted variances
        """
        obs_t = _as_2d(obs, int(obs.shape[0]), self.device, self.max_logvar.dtype)
        act_t = _as_2d(actions, obs_t.shape[0], self.device, self.max_logvar.dtype)
        x = self.input_normalizer.normalize(torch.cat((obs_t, act_t), dim=-1))
        mean, logvar = self._forward(x.expand(self.n_particles, -1, -1), self._member_index())
        # a Bernoulli cost on the probability scale: its variance p(1 - p) is the aleatoric part
        mean, var = self._probability_scale(mean, logvar.exp())
        return mean.var(dim=0, correction=0), var.mean(dim=0)

    @torch.no_grad()
    def prediction_errors(
        self, obs: ArrayLike, actions: ArrayLike, rewards: ArrayLike | None, costs: ArrayLike | None, next_obs: ArrayLike
    ) -> tuple[Tensor, Tensor]:
        """
        How well all members predict a batch of transitions (typically ones they were not fitted on), per output, in
        standardised target units.

        :param obs: raw observations ``[N, obs_dim]``
        :param actions: raw actions ``[N, action_dim]``
        :param rewards: rewards ``[N]`` (may be ``None`` if the reward is not learned)
        :param costs: costs ``[N]`` (may be ``None`` if the cost is not learned)
        :param next_obs: raw next observations ``[N, obs_dim]``
        :return: ``(squared_error, nll)``, each ``[out_dim]`` in the target order ``[Δs (or the transform's), r, c]``: the
            mean squared error of the members' mean prediction, and the members' mean negative log-likelihood with its
            constant dropped (a Bernoulli cost's is its cross-entropy)
        """
        if len(obs) < 1:
            raise ValueError("prediction_errors() needs at least one transition")
        inputs, target = self._inputs_and_targets(obs, actions, rewards, costs, next_obs)
        x, y = self.input_normalizer.normalize(inputs), self._standardize_targets(target)
        mean, logvar = self._forward(x.expand(self.n_members, -1, -1))
        squared_error = (self._probability_scale(mean, logvar.exp())[0].mean(dim=0) - y).square().mean(dim=0)
        return squared_error, 0.5 * self._nll(mean, logvar, y).mean(dim=(0, 1))

    def _inputs_and_targets(
        self, obs: ArrayLike, actions: ArrayLike, rewards: ArrayLike | None, costs: ArrayLike | None, next_obs: ArrayLike
    ) -> tuple[Tensor, Tensor]:
        """Raw inputs ``(s, a)`` and targets ``[Δs (or the transform's), r, c]`` (the outputs this model learns), each
        ``[N, ·]``."""
        device, dtype = self.device, self.max_logvar.dtype
        n = int(obs.shape[0])
        obs_t = _as_2d(obs, n, device, dtype)
        inputs = torch.cat((obs_t, _as_2d(actions, n, device, dtype)), dim=-1)
        next_obs_t = _as_2d(next_obs, n, device, dtype)
        targets = [next_obs_t - obs_t if self.transform is None else self.transform.targets(obs_t, next_obs_t)]
        if self.learn_reward:
            if rewards is None:
                raise ValueError("learn_reward=True needs rewards")
            targets.append(_as_2d(rewards, n, device, dtype))
        if self.learn_cost:
            if costs is None:
                raise ValueError("learn_cost=True needs costs")
            targets.append(_as_2d(costs, n, device, dtype))
        return inputs, torch.cat(targets, dim=-1)

    def _standardize_targets(self, target: Tensor) -> Tensor:
        """Targets in the units the members predict: standardised, and a Bernoulli cost as ``c / cost_scale``."""
        standardized = self.target_normalizer.normalize(target)
        c = self._bernoulli_index
        if c is not None:
            standardized[:, c] = (target[:, c] / self.cost_scale).clamp(0.0, 1.0)
        return standardized

    @torch.no_grad()
    def spread_calibration(
        self,
        obs: ArrayLike,
        actions: ArrayLike,
        rewards: ArrayLike | None,
        costs: ArrayLike | None,
        next_obs: ArrayLike,
        max_scale: float = 10.0,
        epistemic_only: bool = False,
    ) -> Tensor:
        """
        How much wider the elites' predictive spread must be to cover their error, per output, on transitions the model
        was not fitted on.

        ActSafe's pessimism assumes a calibrated model, |f(z) - μ(z)| <= β σ(z) (As et al. 2025, Assumption 2); this
        measures β per output d as ``β_d = sqrt(E[(y_d - μ̄_d)²] / E[σ²_epi,d + σ²_ale,d])``, with μ̄ the elites' mean
        prediction, σ²_epi the variance across elites of their means and σ²_ale their mean predicted variance, all in
        standardised target units. It is clipped to ``[1, max_scale]``: the spread is never narrowed.

        :param obs: raw observations ``[N, obs_dim]``
        :param actions: raw actions ``[N, action_dim]``
        :param rewards: rewards ``[N]`` (may be ``None`` if the reward is not learned)
        :param costs: costs ``[N]`` (may be ``None`` if the cost is not learned)
        :param next_obs: raw next observations ``[N, obs_dim]``
        :param max_scale: upper clip of β
        :param epistemic_only: measure β against the elites' spread alone, ``E[σ²_epi,d]``: for particles that follow
            the members' means, whose spread is that one (Assumption 2's σ is the epistemic one)
        :return: ``[out_dim]`` β of each output, in the target order ``[Δs, r, c]``; with a ``transform``, the state
            part is measured on the next state itself, one β per observation dim (``[obs_dim + rewards + costs]``): the
            spread is that of the members' next states, and their aleatoric part one draw of each member's noise
        """
        inputs, target = self._inputs_and_targets(obs, actions, rewards, costs, next_obs)
        if inputs.shape[0] < 1:
            raise ValueError("spread_calibration() needs at least one transition")
        if self.transform is not None:
            return self._next_state_calibration(inputs, target, next_obs, max_scale, epistemic_only)
        x, y = self.input_normalizer.normalize(inputs), self._standardize_targets(target)
        squared_error = x.new_zeros(self.out_dim)
        predicted_variance = x.new_zeros(self.out_dim)
        members = self._member_index()
        for start in range(0, x.shape[0], _EVAL_CHUNK):
            xb, yb = x[start : start + _EVAL_CHUNK], y[start : start + _EVAL_CHUNK]
            mean, logvar = self._forward(xb.expand(self.n_particles, -1, -1), members)
            mean, variance = self._probability_scale(mean, logvar.exp())
            squared_error += ((mean.mean(dim=0) - yb) ** 2).sum(dim=0)
            spread = mean.var(dim=0, correction=0)
            predicted_variance += (spread if epistemic_only else spread + variance.mean(dim=0)).sum(dim=0)
        return (squared_error / predicted_variance.clamp_min(1e-12)).sqrt().clamp(1.0, max_scale)

    def _next_state_calibration(
        self, inputs: Tensor, target: Tensor, next_obs: ArrayLike, max_scale: float, epistemic_only: bool
    ) -> Tensor:
        """:meth:`spread_calibration` of a transformed model: β of the next state's dims, then of r and c."""
        assert self.transform is not None
        o, d = self.state_dim, self.obs_dim
        x, y = self.input_normalizer.normalize(inputs), self._standardize_targets(target)
        real = _as_2d(next_obs, inputs.shape[0], inputs.device, inputs.dtype)
        squared_error, predicted_variance = x.new_zeros(d + self.out_dim - o), x.new_zeros(d + self.out_dim - o)
        members = self._member_index()
        t_mean, t_std = self.target_normalizer.mean[:o], self.target_normalizer.std[:o]
        generator = torch.Generator(device=x.device).manual_seed(0)
        for start in range(0, x.shape[0], _EVAL_CHUNK):
            xb, yb = x[start : start + _EVAL_CHUNK], y[start : start + _EVAL_CHUNK]
            obs_b, real_b = inputs[start : start + _EVAL_CHUNK, :d], real[start : start + _EVAL_CHUNK]
            mean, logvar = self._forward(xb.expand(self.n_particles, -1, -1), members)
            states = self.transform.next_obs(obs_b.expand(self.n_particles, -1, -1), mean[..., :o] * t_std + t_mean)
            spread = states.var(dim=0, correction=0)
            if not epistemic_only:
                noise = torch.randn(mean[..., :o].shape, generator=generator, device=x.device, dtype=x.dtype)
                drawn = mean[..., :o] * t_std + t_mean + noise * torch.exp(0.5 * logvar[..., :o]) * t_std
                spread = spread + (self.transform.next_obs(obs_b.expand_as(states), drawn) - states).square().mean(dim=0)
            squared_error[:d] += ((states.mean(dim=0) - real_b) ** 2).sum(dim=0)
            predicted_variance[:d] += spread.sum(dim=0)
            rest_mean, rest_variance = (v[..., o:] for v in self._probability_scale(mean, logvar.exp()))
            squared_error[d:] += ((rest_mean.mean(dim=0) - yb[:, o:]) ** 2).sum(dim=0)
            rest_spread = rest_mean.var(dim=0, correction=0)
            predicted_variance[d:] += (rest_spread if epistemic_only else rest_spread + rest_variance.mean(dim=0)).sum(dim=0)
        return (squared_error / predicted_variance.clamp_min(1e-12)).sqrt().clamp(1.0, max_scale)

    @torch.no_grad()
    def _evaluate(self, x: Tensor, y: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """
        :param x: standardised inputs ``[N, in_dim]``
        :param y: standardised targets ``[N, out_dim]``
        :return: per-member Gaussian NLL per output dim ``[K]``, MSE ``[K]``, mean predicted variance ``[K, out_dim]``
        """
        nll = x.new_zeros(self.n_members)
        mse = x.new_zeros(self.n_members)
        var = x.new_zeros(self.n_members, self.out_dim)
        for start in range(0, x.shape[0], _EVAL_CHUNK):
            xb, yb = x[start : start + _EVAL_CHUNK], y[start : start + _EVAL_CHUNK]
            mean, logvar = self._forward(xb.expand(self.n_members, -1, -1))
            nll += (0.5 * (self._nll(mean, logvar, yb) + _LOG_2PI)).sum(dim=(1, 2))
            variance = logvar.exp()
            var += variance.sum(dim=1)
            mse += ((self._probability_scale(mean, variance)[0] - yb) ** 2).sum(dim=(1, 2))
        n = x.shape[0]
        return nll / (n * self.out_dim), mse / (n * self.out_dim), var / n

    def fit(
        self,
        obs: ArrayLike,
        actions: ArrayLike,
        rewards: ArrayLike | None,
        costs: ArrayLike | None,
        next_obs: ArrayLike,
        *,
        holdout_fraction: float = 0.15,
        max_epochs: int = 50,
        batch_size: int = 256,
        learning_rate: float = 1e-3,
        weight_decay: float = 1e-5,
        patience: int = 5,
        generator: torch.Generator | None = None,
    ) -> dict[str, float]:
        """
        Refit normaliser statistics and train all members on bootstraps of the data, with hold-out early stopping.

        :param obs: raw observations ``[N, obs_dim]``
        :param actions: raw actions ``[N, action_dim]``
        :param rewards: rewards ``[N]`` or ``[N, 1]`` (ignored, may be ``None``, if the reward is not learned)
        :param costs: costs ``[N]`` or ``[N, 1]`` (ignored, may be ``None``, if the cost is not learned)
        :param next_obs: raw next observations ``[N, obs_dim]``
        :param holdout_fraction: share of the data held out for early stopping and elite selection
        :param max_epochs: cap on epochs (passes over each member's bootstrap) for this call
        :param batch_size: mini-batch size per member
        :param learning_rate: Adam learning rate
        :param weight_decay: L2 penalty on the weight matrices
        :param patience: epochs without a >1 % relative hold-out improvement (of any member) before stopping
        :param generator: RNG for the split, the bootstraps and the shuffling
        :return: ``train_nll``, ``holdout_nll`` (mean over members of their best), ``holdout_nll_elites``,
            ``holdout_nll_initial``, ``holdout_mse``, ``epochs``, ``n_train``, ``n_holdout`` (NLL per output dim, standardised)
        """
        device = self.device
        n = int(obs.shape[0])
        if n < 1:
            raise ValueError("fit() needs at least one transition")
        inputs, target = self._inputs_and_targets(obs, actions, rewards, costs, next_obs)
        self.input_normalizer.fit(inputs)
        self.target_normalizer.fit(target)
        c = self._bernoulli_index
        if c is not None:
            self.cost_scale.fill_(max(1.0, float(target[:, c].max())))
        x_all = self.input_normalizer.normalize(inputs)
        y_all = self._standardize_targets(target)

        n_hold = min(round(n * holdout_fraction), n - 1)
        perm = torch.randperm(n, generator=generator, device=device)
        x_tr, y_tr = x_all[perm[n_hold:]], y_all[perm[n_hold:]]
        x_ho, y_ho = (x_all[perm[:n_hold]], y_all[perm[:n_hold]]) if n_hold > 0 else (x_tr, y_tr)
        n_train = x_tr.shape[0]

        member_params = [*self.weights, *self.biases, self.max_logvar, self.min_logvar]
        optimizer = torch.optim.Adam(
            [
                {"params": list(self.weights), "weight_decay": weight_decay},
                {"params": [*self.biases, self.max_logvar, self.min_logvar], "weight_decay": 0.0},
            ],
            lr=learning_rate,
        )
        bootstrap = torch.randint(n_train, (self.n_members, n_train), generator=generator, device=device)
        best_score, _, _ = self._evaluate(x_ho, y_ho)
        initial_score = best_score.clone()
        best_params = [p.detach().clone() for p in member_params]
        epochs_since_improvement = 0
        epochs = 0
        bs = max(1, min(batch_size, n_train))
        for _ in range(max_epochs):
            epochs += 1
            order = torch.rand(self.n_members, n_train, generator=generator, device=device).argsort(dim=1)
            epoch_idx = bootstrap.gather(1, order)
            for start in range(0, n_train, bs):
                idx = epoch_idx[:, start : start + bs]
                mean, logvar = self._forward(x_tr[idx], None)
                # Gaussian NLL (constants dropped), summed over members; log-variance bound regulariser of PETS.
                nll = self._nll(mean, logvar, y_tr[idx]).mean(dim=(1, 2))
                loss = nll.sum() + 0.01 * (self.max_logvar.sum() - self.min_logvar.sum())
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                optimizer.step()
            score, _, _ = self._evaluate(x_ho, y_ho)
            improved = (best_score - score) / best_score.abs().clamp_min(1e-8) > 0.01
            if bool(improved.any()):
                best_score = torch.where(improved, score, best_score)
                with torch.no_grad():
                    for p, best in zip(member_params, best_params, strict=True):
                        best[improved] = p[improved]
                epochs_since_improvement = 0
            else:
                epochs_since_improvement += 1
            if epochs_since_improvement >= patience:
                break

        with torch.no_grad():
            for p, best in zip(member_params, best_params, strict=True):
                p.copy_(best)
            holdout_nll, holdout_mse, _ = self._evaluate(x_ho, y_ho)
            elites = holdout_nll.argsort()[: self.n_elites].sort().values
            self.elite_idx.copy_(elites)
            train_nll, _, train_var = self._evaluate(x_tr, y_tr)
            # σ²_d of the intrinsic reward (OPAX, Sukhija et al. 2024): a per-dim constant, the mean aleatoric variance
            # of Δs on the training data, not the per-state σ² (which inflates out of distribution).
            self.aleatoric_variance.copy_(train_var[elites, : self.state_dim].mean(dim=0))
        return {
            "train_nll": float(train_nll.mean()),
            "holdout_nll": float(holdout_nll.mean()),
            "holdout_nll_elites": float(holdout_nll[elites].mean()),
            "holdout_nll_initial": float(initial_score.mean()),
            "holdout_mse": float(holdout_mse.mean()),
            "epochs": float(epochs),
            "n_train": float(n_train),
            "n_holdout": float(n_hold),
        }

    def extra_repr(self) -> str:
        return (
            f"obs_dim={self.obs_dim}, action_dim={self.action_dim}, n_members={self.n_members}, n_elites={self.n_elites}, "
            f"net_arch={self.net_arch}, learn_reward={self.learn_reward}, learn_cost={self.learn_cost}, "
            f"reward_likelihood={self.reward_likelihood!r}, transform={self.transform!r}"
        )
