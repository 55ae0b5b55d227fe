"""`SafeLoadingPolicy`: LeRobot's `from_pretrained`, after refusing processor JSONs that name code."""

from __future__ import annotations

from lerobot_latent.foundations.checkpoint_files import refuse_unsafe_processors


class SafeLoadingPolicy:
    """Mixin for the project's policy classes (put it before `PreTrainedPolicy` in the bases).

    LeRobot's CLIs load the policy before its processors, so checking the processor JSONs here stops
    `lerobot-eval` and `lerobot-record` on a checkpoint whose processor would import a class (see the
    README, "Loading shared checkpoints").
    """

    @classmethod
    def from_pretrained(cls, pretrained_name_or_path, **kwargs):
        refuse_unsafe_processors(pretrained_name_or_path)
        return super().from_pretrained(pretrained_name_or_path, **kwargs)
