"""Actor-critic policy with a separate cost critic network, for PPOLagrangian and CPO (DESIGN §6)."""

from __future__ import annotations

from functools import partial
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import create_mlp
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from torch import nn


class CostActorCriticPolicy(ActorCriticPolicy):
    """SB3's ``ActorCriticPolicy`` plus a cost critic V_c(s): its own MLP, not a second head on the value net.

    The cost critic reads the value function's features (``vf_features_extractor``; with the default
    ``FlattenExtractor`` that is the plain observation) and is part of ``self.parameters()``, so the policy's
    optimizer trains it. Its parameter names contain ``"value"`` (``cost_value_net``), so TRPO-style code that skips
    the critics' parameters by name skips it too.

    Takes all of ``ActorCriticPolicy``'s arguments, plus:

    :param cost_net_arch: hidden layers of the cost critic; ``None``: the same as the value network's
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Schedule,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.Tanh,
        *args: Any,
        cost_net_arch: list[int] | None = None,
        **kwargs: Any,
    ):
        self.cost_net_arch = cost_net_arch
        super().__init__(observation_space, action_space, lr_schedule, net_arch, activation_fn, *args, **kwargs)

    def _build(self, lr_schedule: Schedule) -> None:
        if self.cost_net_arch is None:
            if isinstance(self.net_arch, dict):
                self.cost_net_arch = list(self.net_arch.get("vf", []))
            else:
                self.cost_net_arch = list(self.net_arch)
        features_dim = self.vf_features_extractor.features_dim
        self.cost_value_net = nn.Sequential(*create_mlp(features_dim, 1, self.cost_net_arch, self.activation_fn))
        super()._build(lr_schedule)
        if self.ortho_init:
            hidden, output = self.cost_value_net[:-1], self.cost_value_net[-1]
            hidden.apply(partial(self.init_weights, gain=np.sqrt(2)))
            output.apply(partial(self.init_weights, gain=1))

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(cost_net_arch=self.cost_net_arch)
        return data

    def critic_parameters(self) -> list[nn.Parameter]:
        """The parameters of the value and cost critics: ``value_net``, ``cost_value_net``, the value layers of
        ``mlp_extractor`` and, when not shared with the actor, ``vf_features_extractor``.

        :return: the critics' parameters, none of the actor's
        """
        modules: list[nn.Module] = [self.mlp_extractor.value_net, self.value_net, self.cost_value_net]
        if not self.share_features_extractor:
            modules.append(self.vf_features_extractor)
        return [param for module in modules for param in module.parameters()]

    def predict_cost_values(self, obs: PyTorchObs) -> th.Tensor:
        """The cost critic's estimate V_c(s).

        :param obs: observation
        :return: the estimated cost values, shape ``(batch, 1)``
        """
        features = super(ActorCriticPolicy, self).extract_features(obs, self.vf_features_extractor)
        return self.cost_value_net(features)


MlpPolicy = CostActorCriticPolicy
