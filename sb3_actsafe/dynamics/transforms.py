"""What the ensemble learns of a transition, and how a next state is made from it (PETS's target and observation
post-processing, Chua et al. 2018).

By default the ensemble learns Δs = s' - s. An observation with structure can make that task smaller:
:class:`RigidObjects` is for observations that hold the xy of objects fixed in the world, in the frame of a robot that
moves in the plane (the Safety-Gymnasium coordinate ids). Between two steps every such object moves by the same rigid
motion of the robot, ``p' = R(-Δψ) (p - Δr)``, with Δr the robot's displacement and Δψ its turn, both in its own frame
at s. The ensemble then learns Δ of the other dims and the three numbers (Δr, Δψ), and every fixed object's next xy
follows exactly; learning each object's Δp instead is learning one bilinear function of the turn and the object's
position per object. An object that moves on its own (a gremlin, a pushed box) is carried by the same motion, and the
ensemble learns only its own displacement, ``p' - R(-Δψ) (p - Δr)``, as it learns the change of a velocity beyond its
turn, ``v' - R(-Δψ) v``.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Protocol

import torch
from torch import Tensor


class TargetTransform(Protocol):
    """The state targets of a transition and the next state they make.

    :param target_dim: Z, the number of state targets
    """

    target_dim: int

    def targets(self, obs: Tensor, next_obs: Tensor) -> Tensor:
        """The state targets ``[..., Z]`` of transitions ``obs -> next_obs`` (``[..., D]`` each)."""
        ...

    def next_obs(self, obs: Tensor, targets: Tensor) -> Tensor:
        """The next state ``[..., D]`` that ``targets`` ``[..., Z]`` make from ``obs`` ``[..., D]``."""
        ...


class RigidObjects:
    """Objects fixed in the world, observed as xy in the frame of a robot that moves in the plane (yaw only).

    The targets are ``[Δ of every other dim, Δr_x, Δr_y, Δψ]``, where for a carried object (``carried_xy``) the Δ of
    its xy is its own displacement ``p' - R(-Δψ) (p - Δr)`` and for a carried vector (``carried_vectors``, a world
    vector such as a velocity, in the robot frame) ``v' - R(-Δψ) v``. Δr and Δψ of a recorded transition are the 2-D
    Procrustes fit of the fixed objects' positions at s and s' (exact when they are fixed); an object that is not
    fixed (a vase that is pushed, a goal that respawns) must not be listed as fixed, or its transitions kept out of
    the fit.

    :param obs_dim: D
    :param fixed_xy: the index of each fixed object's x in the observation (its y follows); at least two objects
    :param carried_xy: the index of the x of each object that moves on its own
    :param carried_vectors: the index of the x of each world vector observed in the robot frame
    """

    def __init__(
        self, obs_dim: int, fixed_xy: Sequence[int], carried_xy: Sequence[int] = (), carried_vectors: Sequence[int] = ()
    ) -> None:
        starts = sorted(int(i) for i in fixed_xy)
        if len(starts) < 2 or len(set(starts)) != len(starts):
            raise ValueError(f"RigidObjects needs the x index of two or more distinct fixed objects, got {fixed_xy!r}")
        pairs = sorted(starts + [int(i) for i in carried_xy] + [int(i) for i in carried_vectors])
        if pairs[0] < 0 or pairs[-1] + 2 > obs_dim or any(b - a < 2 for a, b in itertools.pairwise(pairs)):
            raise ValueError(
                f"the fixed objects' xy {list(fixed_xy)!r}, the carried objects' {list(carried_xy)!r} and the carried "
                f"vectors {list(carried_vectors)!r} must be disjoint pairs within the {obs_dim} dims"
            )
        self.obs_dim = obs_dim
        self.fixed_xy = starts
        self.carried_xy = sorted(int(i) for i in carried_xy)
        self.carried_vectors = sorted(int(i) for i in carried_vectors)
        fixed = [i + k for i in starts for k in (0, 1)]
        self._fixed = torch.tensor(fixed)
        self._x, self._y = torch.tensor(starts), torch.tensor(starts) + 1
        self._free = torch.tensor([i for i in range(obs_dim) if i not in set(fixed)], dtype=torch.long)
        # where each carried pair's x and y sit among the free dims' targets
        position = {int(dim): k for k, dim in enumerate(self._free)}
        self._carried_x = torch.tensor([position[i] for i in self.carried_xy], dtype=torch.long)
        self._vector_x = torch.tensor([position[i] for i in self.carried_vectors], dtype=torch.long)
        self.target_dim = len(self._free) + 3

    def target_column(self, dim: int) -> int:
        """The column of :meth:`targets` that holds the Δ of observation dim ``dim``.

        :raises ValueError: if ``dim`` is a fixed object's, whose motion is the rigid fit's, not a column of its own
        """
        free = self._free.tolist()
        if dim not in free:
            raise ValueError(f"dim {dim} is a fixed object's x or y (fixed_xy {self.fixed_xy}); it has no target column")
        return free.index(dim)

    def _xy(self, obs: Tensor) -> tuple[Tensor, Tensor]:
        return obs[..., self._x.to(obs.device)], obs[..., self._y.to(obs.device)]

    def targets(self, obs: Tensor, next_obs: Tensor) -> Tensor:
        x, y = self._xy(obs)
        x1, y1 = self._xy(next_obs)
        xc, yc = x - x.mean(-1, keepdim=True), y - y.mean(-1, keepdim=True)
        x1c, y1c = x1 - x1.mean(-1, keepdim=True), y1 - y1.mean(-1, keepdim=True)
        # p' = Φ p + t with Φ = R(φ): φ maximises Σ p'_c · Φ p_c (2-D Procrustes); then Δψ = -φ and Δr = -Φᵀ t
        phi = torch.atan2((xc * y1c - yc * x1c).sum(-1), (xc * x1c + yc * y1c).sum(-1))
        cos, sin = torch.cos(phi), torch.sin(phi)
        tx = x1.mean(-1) - (cos * x.mean(-1) - sin * y.mean(-1))
        ty = y1.mean(-1) - (sin * x.mean(-1) + cos * y.mean(-1))
        dr = torch.stack((-(cos * tx + sin * ty), -(-sin * tx + cos * ty)), dim=-1)
        free = self._free.to(obs.device)
        deltas = next_obs[..., free] - self._carry(obs[..., free], dr, -phi)
        return torch.cat((deltas, dr, -phi[..., None]), dim=-1)

    def _carry(self, free: Tensor, dr: Tensor, dpsi: Tensor) -> Tensor:
        """The free dims ``[..., F]`` after the robot's motion alone: the carried objects at ``R(-Δψ) (p - Δr)``, the
        carried vectors at ``R(-Δψ) v``, every other dim unchanged (``free`` itself when nothing is carried)."""
        if len(self._carried_x) == 0 and len(self._vector_x) == 0:
            return free
        carried = free.clone()
        cos, sin = torch.cos(dpsi)[..., None], torch.sin(dpsi)[..., None]
        for columns, shift in ((self._carried_x, dr), (self._vector_x, None)):
            if len(columns) == 0:
                continue
            x_col = columns.to(free.device)
            px, py = free[..., x_col], free[..., x_col + 1]
            if shift is not None:
                px, py = px - shift[..., :1], py - shift[..., 1:]
            carried[..., x_col] = cos * px + sin * py
            carried[..., x_col + 1] = -sin * px + cos * py
        return carried

    def next_obs(self, obs: Tensor, targets: Tensor) -> Tensor:
        n_free = len(self._free)
        dr, dpsi = targets[..., n_free : n_free + 2], targets[..., n_free + 2]
        x, y = self._xy(obs)
        px, py = x - dr[..., :1], y - dr[..., 1:]
        # R(-Δψ) applied to p - Δr
        cos, sin = torch.cos(dpsi)[..., None], torch.sin(dpsi)[..., None]
        next_obs = obs.clone()
        free = self._free.to(obs.device)
        next_obs[..., free] = self._carry(obs[..., free], dr, dpsi) + targets[..., :n_free]
        next_obs[..., self._x.to(obs.device)] = cos * px + sin * py
        next_obs[..., self._y.to(obs.device)] = -sin * px + cos * py
        return next_obs

    def __repr__(self) -> str:
        carried = f", carried_xy={self.carried_xy}" if self.carried_xy else ""
        vectors = f", carried_vectors={self.carried_vectors}" if self.carried_vectors else ""
        return f"RigidObjects(obs_dim={self.obs_dim}, fixed_xy={self.fixed_xy}{carried}{vectors})"
