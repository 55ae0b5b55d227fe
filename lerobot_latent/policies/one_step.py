"""`OneStepDeltas`: LeRobot's delta-index properties of a policy that reads the current frame and commands
one action."""

from __future__ import annotations


class OneStepDeltas:
    """Mixin for the project's policy configs (put it before `PreTrainedConfig` in the bases): no frames
    besides the current one are loaded for observations, actions or rewards (`None`)."""

    @property
    def observation_delta_indices(self) -> list[int] | None:
        return None

    @property
    def action_delta_indices(self) -> None:
        return None

    @property
    def reward_delta_indices(self) -> None:
        return None
