"""Distance of states to the training data, in units of the training data's own spread.

The measure itself (novelty, its held-out scale and threshold) is `lerobot_latent.policies.familiarity`,
which the `latent_action` policy's guard also runs at every control step; `StateCoverage` fits it on a
trial's training data and adds what the studies report: `Excursion`, how far one trial went.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lerobot_latent.policies.familiarity import Familiarity, calibrate


@dataclass(frozen=True)
class Excursion:
    """How far one trial went from the training data.

    Attributes:
        max_novelty: The largest novelty over the trial's states.
        left: Whether some state was beyond the coverage's threshold.
        first_step: The first step beyond the threshold (`None` if it never left).
        steps_outside: How many steps were beyond the threshold.
    """

    max_novelty: float
    left: bool
    first_step: int | None
    steps_outside: int


class StateCoverage(Familiarity):
    """The training states, and the novelty of new states against them (`policies.familiarity`).

    Args:
        states: Training states, `(n, d)`.
        episode_index: Episode of every training state, `(n,)` (at least 2 episodes).
        k: Nearest training states a novelty averages over.
        folds: Groups of episodes for the held-out scale (at most the number of episodes).
        quantile: Quantile of the held-out novelties that is the threshold.
    """

    def __init__(
        self,
        states: np.ndarray,
        episode_index: np.ndarray,
        k: int = 5,
        folds: int = 5,
        quantile: float = 0.99,
    ):
        super().__init__(calibrate(states, episode_index, k, folds, quantile))

    @classmethod
    def from_dataset(cls, dataset, key: str = "observation.state", **kwargs) -> StateCoverage:
        """The coverage of a LeRobotDataset's `key` column (by default the robot state)."""
        from lerobot_latent.training.data import episode_indices, load_columns

        return cls(load_columns(dataset, [key])[key].numpy(), episode_indices(dataset), **kwargs)

    def excursion(self, states: np.ndarray) -> Excursion:
        """How far one trial (its states in order, `(T, d)`) went beyond the training data."""
        if len(states) == 0:
            return Excursion(0.0, False, None, 0)
        novelty = self.novelty(states)
        outside = np.flatnonzero(novelty > self.threshold)
        return Excursion(
            max_novelty=float(novelty.max()),
            left=bool(len(outside)),
            first_step=int(outside[0]) if len(outside) else None,
            steps_outside=int(len(outside)),
        )
