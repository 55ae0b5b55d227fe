"""Distance of states to the training data, in units of the training data's own spread.

Losey et al. (§VII) saw latent actions turn erratic once the robot left the demonstrated states. A state's
*novelty* here is the mean Euclidean distance to its `k` nearest training states, after standardizing
every state dimension by the training data's standard deviation, divided by the typical novelty of a
demonstration that was *not* trained on: the training episodes are split into `folds` groups by episode,
and each group's frames are measured against the other groups. So novelty 1 is as far from the data as
a typical new demonstration; `threshold` (the `quantile` of those held-out novelties) is where a state
counts as outside the training data. Splitting by episode matters: neighbouring frames of one episode
are almost identical, so measuring frames against their own episode would make every new state look far.

`StateCoverage` is the reusable measure (a study reports excursions per trial with it; a fallback
mechanism can ask it at run time); `Excursion` summarizes one trial.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

#: Standard deviations below this count as constant dimensions (not used to scale).
MIN_STD = 1e-8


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


class StateCoverage:
    """The training states, and the novelty of new states against them (module docstring).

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
        states = np.asarray(states, dtype=np.float64)
        episode_index = np.asarray(episode_index)
        if states.ndim != 2 or len(states) != len(episode_index):
            raise ValueError(
                f"states must be (n, d) with one episode index per state, got {states.shape} states and "
                f"{episode_index.shape} episode indices."
            )
        if not np.all(np.isfinite(states)):
            raise ValueError("The training states contain non-finite values; drop those frames first.")
        episodes = np.unique(episode_index)
        if len(episodes) < 2:
            raise ValueError(f"The held-out scale needs at least 2 training episodes, got {len(episodes)}.")
        if k < 1 or not 0 < quantile < 1:
            raise ValueError(f"k must be at least 1 and quantile in (0, 1), got k={k}, quantile={quantile}.")
        self.k = k
        self.mean = states.mean(axis=0)
        std = states.std(axis=0)
        self.std = np.where(std > MIN_STD, std, 1.0)
        standardized = self._standardize(states)
        self.tree = cKDTree(standardized)
        groups = np.random.default_rng(0).permutation(episodes)
        held_out = []
        for fold in np.array_split(groups, min(folds, len(episodes))):
            inside = np.isin(episode_index, fold)
            tree = cKDTree(standardized[~inside])
            held_out.append(self._mean_distance(tree, standardized[inside], min(k, int((~inside).sum()))))
        held_out = np.concatenate(held_out)
        self.scale = max(float(np.median(held_out)), MIN_STD)
        self.threshold = float(np.quantile(held_out / self.scale, quantile))

    @classmethod
    def from_dataset(cls, dataset, key: str = "observation.state", **kwargs) -> StateCoverage:
        """The coverage of a LeRobotDataset's `key` column (by default the robot state)."""
        from lerobot_latent.training.data import episode_indices, load_columns

        return cls(load_columns(dataset, [key])[key].numpy(), episode_indices(dataset), **kwargs)

    def novelty(self, states: np.ndarray) -> np.ndarray:
        """Novelty of every state, `(T,)` (1: as far as a typical held-out demonstration; a state with a
        non-finite entry is infinitely novel)."""
        states = np.atleast_2d(np.asarray(states, dtype=np.float64))
        if states.shape[1] != len(self.mean):
            raise ValueError(f"States have {states.shape[1]} dimensions, the training data {len(self.mean)}.")
        finite = np.all(np.isfinite(states), axis=1)
        novelty = np.full(len(states), np.inf)
        if finite.any():
            distances = self._mean_distance(self.tree, self._standardize(states[finite]), self.k)
            novelty[finite] = distances / self.scale
        return novelty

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

    def _standardize(self, states: np.ndarray) -> np.ndarray:
        return (states - self.mean) / self.std

    @staticmethod
    def _mean_distance(tree: cKDTree, points: np.ndarray, k: int) -> np.ndarray:
        distances, _ = tree.query(points, k=k)
        return distances.reshape(len(points), -1).mean(axis=1)
