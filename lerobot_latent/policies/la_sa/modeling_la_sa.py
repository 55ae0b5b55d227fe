"""Learned latent actions with shared autonomy (Jeon, Losey and Sadigh, RSS 2020) as a LeRobot policy.

    belief b ← Bayes(b, motion of the controlled point, goals)     (`tracking.GoalTracker`, per episode)
    φ(z, s, b): the `latent_action` decoder, conditioned on the state and the belief
    a = (1 − α)·φ(z, s, b) + α·J⁺(q)·Σ_g b(g)·v_g(s),   α = weight(assistance)·confidence(b)
    loss = the `latent_action` loss + entropy_weight·‖a − φ(z, s, b̃)‖²,  b̃ ~ Dirichlet(1)

In training the belief of every frame is the tracker's run over its demonstration (`demonstration_beliefs`),
looked up by the frame's global `index`; at run time the tracker runs over the robot's observed motion.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import torch
from lerobot.utils.constants import ACTION, OBS_STATE
from torch import Tensor, nn

from lerobot_latent.policies.la_sa.configuration_la_sa import OBS_BELIEF, LaSaConfig
from lerobot_latent.policies.la_sa.tracking import GoalTracker, confidence, demonstration_beliefs
from lerobot_latent.policies.latent_action.modeling_latent_action import LatentActionPolicy, as_rows
from lerobot_latent.policies.latent_action.processor_latent_action import normalization_affines

#: Buffers of the normalizations `select_action` undoes, `(2, dim)`: row 0 the scale, row 1 the offset of
#: normalized = scale · value + offset.
UNIT_BUFFERS = ("state_affine", "goal_affine", "action_affine")


class LaSaPolicy(LatentActionPolicy):
    """`latent_action` with the belief as a decoder condition and blending with goal assistance."""

    config_class = LaSaConfig
    name = "la_sa"

    def __init__(self, config: LaSaConfig, dataset_stats=None, dataset_meta=None, **kwargs):
        if dataset_meta is not None:
            config.fps = round(dataset_meta.fps)
        super().__init__(config, dataset_stats=dataset_stats, dataset_meta=dataset_meta, **kwargs)
        self.tracker = GoalTracker(config.assistance_config())
        features = config.input_features
        dims = (features[OBS_STATE].shape[0], features[config.goal_key].shape[0], config.action_dim)
        for name, dim in zip(UNIT_BUFFERS, dims, strict=True):
            self.register_buffer(name, torch.stack([torch.ones(dim), torch.zeros(dim)]).double())
        if dataset_stats is not None:
            self.set_statistics(dataset_stats)
        #: The belief of every training frame by its global `index` (not saved: training only).
        self.register_buffer("demo_beliefs", None, persistent=False)
        if dataset_meta is not None:
            self.demo_beliefs = torch.as_tensor(
                demonstration_beliefs(self.tracker, dataset_meta.root)
            ).float()
        #: The last `select_action` step's α per row.
        self.assist_alpha: np.ndarray | None = None

    def set_statistics(self, dataset_stats: dict) -> None:
        """`latent_action`'s, and the normalizations of the state, the goals and the action (what
        `select_action` undoes). The parent's `__init__` calls it before the unit buffers exist."""
        super().set_statistics(dataset_stats)
        if not hasattr(self, UNIT_BUFFERS[0]):
            return
        config = self.config
        affines = normalization_affines(config, dataset_stats, (OBS_STATE, config.goal_key))
        for name, key in zip(UNIT_BUFFERS, (OBS_STATE, config.goal_key, ACTION), strict=True):
            getattr(self, name).copy_(torch.stack(affines[key]))

    def dataset_keys(self) -> list[str]:
        """The dataset columns training reads: the recorded condition keys, the action and each frame's
        global `index` (to look its belief up)."""
        recorded = [key for key in self.config.condition_keys if key != OBS_BELIEF]
        return list(dict.fromkeys([*recorded, ACTION, "index"]))

    def with_belief(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        """`batch` with each frame's demonstration belief under `OBS_BELIEF` (unless it has one)."""
        if OBS_BELIEF in batch:
            return batch
        if self.demo_beliefs is None or "index" not in batch:
            raise ValueError(
                "la_sa training needs each frame's belief: build the policy with the dataset "
                "(make_policy(..., ds_meta=...)) and give the batch its frames' 'index' "
                f"(it has {sorted(batch)})."
            )
        index = torch.as_tensor(batch["index"]).reshape(-1).long().to(self.demo_beliefs.device)
        if len(index) and (index.min() < 0 or index.max() >= len(self.demo_beliefs)):
            raise ValueError(
                f"la_sa: frame index {int(index.max())} is outside the {len(self.demo_beliefs)} frames whose "
                "beliefs were computed; train on the dataset the policy was built with."
            )
        state = batch[OBS_STATE]
        return {**batch, OBS_BELIEF: self.demo_beliefs[index].to(dtype=state.dtype, device=state.device)}

    def condition(self, batch: dict[str, Tensor]) -> Tensor:
        return super().condition(self.with_belief(batch))

    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict]:
        return super().forward(self.with_belief(batch))

    def loss_terms(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        """The `latent_action` loss plus `entropy_weight` times the goal-entropy term (module docstring)."""
        terms = super().loss_terms(batch)
        if not self.config.entropy_weight:
            return terms
        action = batch[ACTION]
        latent, _ = self.model.encode(self.condition(batch), action)
        exponential = torch.empty(len(action), self.config.num_goals, device=action.device).exponential_()
        random_belief = (exponential / exponential.sum(-1, keepdim=True)).to(action.dtype)
        condition = torch.cat(
            [random_belief if key == OBS_BELIEF else batch[key] for key in self.config.condition_keys], dim=-1
        )
        entropy_loss = nn.functional.mse_loss(self.model.decode(latent, condition), action)
        terms["loss"] = terms["loss"] + self.config.entropy_weight * entropy_loss
        terms["entropy_loss"] = entropy_loss
        return terms

    def reset(self) -> None:
        """Start new episodes: `latent_action`'s state, and uniform beliefs."""
        super().reset()
        self.tracker.reset()
        self.assist_alpha = None

    def branch(self, rows: int, mode: int | None = None) -> LaSaPolicy:
        """A copy whose belief is row 0's, repeated `rows` times (one mode: 0); this policy unchanged."""
        if mode not in (None, 0):
            raise ValueError(f"A la_sa policy has one mode (0), got mode {mode}.")
        branch = copy.copy(self)
        branch.tracker = self.tracker.branch(rows)
        return branch

    def raw_rows(self, batch: dict[str, Any], key: str, affine: Tensor) -> np.ndarray:
        """The normalized `batch[key]` back in its own units, float64 rows."""
        if key not in batch:
            raise KeyError(
                f"The la_sa policy reads '{key}' (the joint state and the goals), but the batch only has "
                f"{sorted(batch)}; evaluate on an env with goals (e.g. --env.type=robosuite_feed)."
            )
        rows = torch.from_numpy(as_rows(batch[key], key, affine.shape[1], np.float64))
        return ((rows - affine[1]) / affine[0]).numpy()

    @torch.no_grad()
    def select_action(self, batch: dict[str, Any], **kwargs) -> Tensor:
        """The blended command, normalized `(B, action_dim)` (module docstring).

        The belief is updated from the robot's motion first, then φ(z, s, b) is `latent_action`'s
        `select_action` with it (deadband and non-finite rows come out as NaN, which the postprocessor's
        `latent_action_safety` step turns into the zero command; they get no assistance).
        """
        config = self.config
        joints = self.raw_rows(batch, OBS_STATE, self.state_affine)
        goal_rows = self.raw_rows(batch, config.goal_key, self.goal_affine)
        if len(goal_rows) != len(joints):
            raise ValueError(f"'{config.goal_key}' has {len(goal_rows)} rows, '{OBS_STATE}' {len(joints)}.")
        valid = np.isfinite(joints).all(-1) & np.isfinite(goal_rows).all(-1)
        belief = self.tracker.step(joints, goal_rows, valid)
        phi = super().select_action({**batch, OBS_BELIEF: torch.as_tensor(belief)})
        stick = as_rows(batch[config.latent_key], config.latent_key, config.latent_dim, np.float64)
        norm_sq = np.einsum("ij,ij->i", stick, stick)  # non-finite for a row with a NaN or inf
        moving = valid & np.isfinite(norm_sq) & (norm_sq >= config.deadband * config.deadband)
        alpha = np.where(moving, config.assist_weight * confidence(belief, config.confidence), 0.0)
        self.assist_alpha = alpha
        rows = np.flatnonzero(alpha > 0)
        if not len(rows):
            return phi
        scale, offset = self.action_affine.cpu()
        latent_command = (phi[rows].cpu().double() - offset) / scale
        assist = latent_command.clone()
        assist[:, : self.tracker.config.n_joints] = torch.as_tensor(
            self.tracker.assistance(joints[rows], goal_rows[rows], belief[rows], np.ones(len(rows), bool))
        )
        weight = torch.as_tensor(alpha[rows])[:, None]
        blended = (1.0 - weight) * latent_command + weight * assist
        phi[rows] = (blended * scale + offset).to(dtype=phi.dtype, device=phi.device)
        return phi
