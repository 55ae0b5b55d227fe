"""How familiar states are: their distance to the training states, in units of the data's own spread.

Losey et al. (§VII) saw latent actions turn erratic once the robot left the demonstrated states. A state's
*novelty* is the mean Euclidean distance to its `k` nearest training states, after standardizing every
state dimension by the training data's standard deviation, divided by the typical novelty of a
demonstration that was *not* trained on: the training episodes are split into `folds` groups by episode,
and each group's frames are measured against the other groups (`calibrate`). So novelty 1 is as far from
the data as a typical new demonstration; `threshold` (the `quantile` of those held-out novelties) is where
a state counts as outside the training data. Splitting by episode matters: neighbouring frames of one
episode are almost identical, so measuring frames against their own episode would make every new state
look far.

This is the one implementation of the measure: `lerobot_latent.coverage.StateCoverage` (the studies'
excursions) builds on `Familiarity`, and the `latent_action` policy's guard (`latent_action/guard.py`)
stores its parts in the checkpoint and asks it at every control step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

#: Standard deviations below this count as constant dimensions (not used to scale).
MIN_STD = 1e-8


@dataclass(frozen=True)
class FamiliarityParts:
    """What a fitted familiarity model consists of (what a checkpoint stores).

    Attributes:
        states: The training states, `(n, d)`, in state units.
        mean: Their mean per dimension, `(d,)`.
        std: Their standard deviation per dimension (1 for constant dimensions), `(d,)`.
        scale: The median held-out novelty before scaling (the unit of novelty).
        threshold: The `quantile` of the held-out novelties: beyond it a state is outside the data.
        k: Nearest training states a novelty averages over.
    """

    states: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    scale: float
    threshold: float
    k: int


def calibrate(
    states: np.ndarray, episode_index: np.ndarray, k: int = 5, folds: int = 5, quantile: float = 0.99
) -> FamiliarityParts:
    """Fit the measure on training states `(n, d)` with the episode of each `(n,)` (module docstring)."""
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
    mean = states.mean(axis=0)
    std = states.std(axis=0)
    std = np.where(std > MIN_STD, std, 1.0)
    standardized = (states - mean) / std
    groups = np.random.default_rng(0).permutation(episodes)
    held_out = []
    for fold in np.array_split(groups, min(folds, len(episodes))):
        inside = np.isin(episode_index, fold)
        tree = cKDTree(standardized[~inside])
        held_out.append(mean_distance(tree, standardized[inside], min(k, int((~inside).sum())))[0])
    held_out = np.concatenate(held_out)
    scale = max(float(np.median(held_out)), MIN_STD)
    threshold = float(np.quantile(held_out / scale, quantile))
    return FamiliarityParts(states, mean, std, scale, threshold, k)


def mean_distance(tree: cKDTree, points: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The mean distance of each point `(m, d)` to its `k` nearest tree points, and the nearest's index."""
    distances, index = tree.query(points, k=k)
    return distances.reshape(len(points), -1).mean(axis=1), index.reshape(len(points), -1)[:, 0]


class Familiarity:
    """The novelty of new states against fitted training states (module docstring).

    Args:
        parts: The fitted model (`calibrate`, or read back from a checkpoint).
    """

    def __init__(self, parts: FamiliarityParts):
        problems = parts_problems(parts)
        if problems:
            raise ValueError(f"Unusable familiarity model: {'; '.join(problems)}.")
        self.parts = parts
        self.k = min(parts.k, len(parts.states))
        self.mean, self.std = parts.mean, parts.std
        self.scale, self.threshold = parts.scale, parts.threshold
        self.states = parts.states
        standardized = self._standardize(parts.states)
        self.standardized = standardized
        self.tree = cKDTree(standardized)
        #: The last `nearest_one` query (`bounds_one`): its state, the sum of its k nearest distances and
        #: their indices, and the gap between its two nearest; None before the first.
        self._last: tuple[np.ndarray, float, np.ndarray] | None = None
        self._last_gap = 0.0
        # `nearest_state_one`: |x − p|² = |x|² − 2 (x·p − |p|²/2), so the nearest p maximizes the bracket.
        self._columns = np.asfortranarray(standardized)
        self._half_squares = 0.5 * np.einsum("ij,ij->i", standardized, standardized)

    def novelty(self, states: np.ndarray) -> np.ndarray:
        """Novelty of every state, `(T,)` (1: as far as a typical held-out demonstration; a state with a
        non-finite entry is infinitely novel)."""
        return self.nearest(states)[0]

    def nearest(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Novelty `(T,)` and the nearest training state `(T, d)` (in the standardized metric) of every
        state; a state with a non-finite entry has infinite novelty and itself as its nearest."""
        states = np.atleast_2d(np.asarray(states, dtype=np.float64))
        if len(states) == 1 and states.shape[1] == len(self.mean):
            return self._nearest_one(states[0])
        if states.shape[1] != len(self.mean):
            raise ValueError(f"States have {states.shape[1]} dimensions, the training data {len(self.mean)}.")
        finite = np.all(np.isfinite(states), axis=1)
        novelty = np.full(len(states), np.inf)
        nearest = states.copy()
        if finite.all():
            distances, index = mean_distance(self.tree, self._standardize(states), self.k)
            return distances / self.scale, self.states[index]
        if finite.any():
            distances, index = mean_distance(self.tree, self._standardize(states[finite]), self.k)
            novelty[finite] = distances / self.scale
            nearest[finite] = self.states[index]
        return novelty, nearest

    def _nearest_one(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`nearest` of one state `(d,)`: `nearest_one` as arrays."""
        novelty, nearest = self.nearest_one(state)
        return np.array([novelty]), nearest[None].copy()

    def nearest_one(self, state: np.ndarray) -> tuple[float, np.ndarray]:
        """Novelty and nearest training state of one state `(d,)` (a control step: one k-d tree query
        without the batch's overhead; `inf` and the state itself if not finite). The returned state is a
        view of the stored states: do not modify it."""
        if not np.isfinite(state.dot(state)):
            return float("inf"), state
        distances, index = self.tree.query((state - self.mean) / self.std, k=self.k)
        distances, index = np.atleast_1d(distances), np.atleast_1d(index)
        total = float(np.sum(distances))
        self._last = (state.copy(), total, index)
        self._last_gap = float(distances[1] - distances[0]) if len(distances) > 1 else 0.0
        return total / self.k / self.scale, self.states[index[0]]

    def bounds_one(self, state: np.ndarray) -> tuple[float, float, np.ndarray | None]:
        """What the last `nearest_one` query proves about one finite state `(d,)` without a search:
        bounds on its novelty and its nearest training state if it cannot have changed (else `None`);
        `(0, inf, None)` before any query.

        Each distance to a training state is 1-Lipschitz in the (standardized) state, and so is the mean
        of the k smallest, so after moving δ the novelty is within ±δ/scale of the last one; the last
        nearest stays the nearest while 2δ is below the gap to the second nearest."""
        if self._last is None:
            return 0.0, float("inf"), None
        last_state, last_total, last_index = self._last
        moved = (state - last_state) / self.std
        delta = float(np.sqrt(moved.dot(moved)))
        unit = self.k * self.scale
        nearest = self.states[last_index[0]] if 2.0 * delta < self._last_gap else None
        return max(last_total - self.k * delta, 0.0) / unit, (last_total + self.k * delta) / unit, nearest

    def upper_bound_one(self, state: np.ndarray) -> float:
        """A tighter upper bound on the novelty of one finite state `(d,)` than `bounds_one`'s: the mean
        distance to the last `nearest_one` query's k nearest training states (any k states bound the k
        nearest); `inf` before any query."""
        if self._last is None:
            return float("inf")
        offsets = self.standardized[self._last[2]] - (state - self.mean) / self.std
        return float(np.sqrt(np.einsum("ij,ij->i", offsets, offsets)).sum()) / (self.k * self.scale)

    def nearest_state_one(self, state: np.ndarray) -> np.ndarray:
        """The nearest training state of one finite state `(d,)` by brute force (one matrix-vector
        product, no novelty): the k-d tree's up to float rounding among (almost) exactly tied states, and
        cheaper far from the data, where the tree visits many cells."""
        scores = self._columns.dot((state - self.mean) / self.std)
        scores -= self._half_squares
        return self.states[scores.argmax()]

    def _standardize(self, states: np.ndarray) -> np.ndarray:
        return (states - self.mean) / self.std


def parts_problems(parts: FamiliarityParts) -> list[str]:
    """Why `parts` cannot be a familiarity model (empty: it can)."""
    states = np.asarray(parts.states)
    d = len(np.asarray(parts.mean))
    problems = []
    if states.ndim != 2 or len(states) < 1 or states.shape[1] != d or np.shape(parts.std) != (d,):
        problems.append(
            f"states {states.shape}, mean {np.shape(parts.mean)} and std {np.shape(parts.std)} must be "
            "(n >= 1, d), (d,) and (d,)"
        )
    values = [states, parts.mean, parts.std, parts.scale, parts.threshold]
    if not all(np.all(np.isfinite(np.asarray(v, dtype=np.float64))) for v in values):
        problems.append("non-finite values")
    elif not (np.all(np.asarray(parts.std) > 0) and parts.scale > 0 and parts.threshold > 0):
        problems.append(
            f"std, scale and threshold must be positive, got std min {np.min(parts.std)}, scale "
            f"{parts.scale}, threshold {parts.threshold}"
        )
    if parts.k < 1:
        problems.append(f"k must be at least 1, got {parts.k}")
    return problems
