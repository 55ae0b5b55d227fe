"""What a simulated person learns about an interface: recursive least squares from input to motion.

A person who drives an unfamiliar interface watches what each push of the stick does and builds an
expectation of it. `RLSInterfaceModel` is that expectation: for every interface mode `m` a linear map
from the stick input `u` (plus a constant, since an interface may move while the stick rests) to the
task-space motion `Δp` it caused,

    Δp ≈ Θ_mᵀ [u; 1],

fitted online by recursive least squares with exponential forgetting, so that it tracks effects that
change as the robot moves (a learned latent action's effect depends on the state). It starts from no
knowledge (`Θ = 0`, a broad prior covariance) and persists across episodes.

`PositionalRLSInterfaceModel` lets that map depend on where the watched point is: the same recursive
least squares on the features `[u; 1] ⊗ [1; x − x₀]` (`x` the watched position, `x₀` the first one
seen), so that each mode's map is affine in the position,

    Δp ≈ (Θ_m,0 + Σ_i (x − x₀)_i Θ_m,i)ᵀ [u; 1],

a local linear model of a map that turns or stretches across the workspace. With forgetting it is a
locally weighted fit around the recent path, without the lag of a constant map fitted to it.
Both see only what a person sees: the input they gave and the watched position before and after.
"""

from __future__ import annotations

from typing import Any

import numpy as np


class RLSInterfaceModel:
    """Per-mode recursive least squares from stick input to task-space motion, with forgetting.

    Args:
        axes: Stick axes (the input's size).
        dim: Task-space dimensions (the size of `Δp`).
        num_modes: Interface modes; each has its own map.
        forgetting: Forgetting factor `λ` in `(0, 1]`: a sample `n` updates old weighs `λⁿ`
            (memory ≈ `1 / (1 - λ)` updates); `1` never forgets.
        prior_variance: Initial covariance `P₀ = prior_variance · I` (large = no prior knowledge). It
            also bounds the covariance's trace, so that forgetting cannot blow it up in directions the
            person does not excite (covariance wind-up).
        familiar_after: Updates with a non-zero input after which a mode counts as familiar.
    """

    def __init__(
        self,
        axes: int,
        dim: int,
        num_modes: int = 1,
        forgetting: float = 0.95,
        prior_variance: float = 100.0,
        familiar_after: int | None = None,
    ):
        if axes < 1 or dim < 1 or num_modes < 1:
            raise ValueError(f"axes, dim and num_modes must be >= 1, got {axes}, {dim}, {num_modes}")
        if not 0.0 < forgetting <= 1.0:
            raise ValueError(f"forgetting must be in (0, 1], got {forgetting}")
        if not prior_variance > 0.0:
            raise ValueError(f"prior_variance must be > 0, got {prior_variance}")
        self.axes, self.dim, self.num_modes = axes, dim, num_modes
        self.forgetting = forgetting
        self.prior_variance = prior_variance
        self.familiar_after = 2 * (axes + 1) if familiar_after is None else familiar_after
        n = self._size()
        self.theta = np.zeros((num_modes, n, dim))
        self.cov = np.tile(prior_variance * np.eye(n), (num_modes, 1, 1))
        self.updates = np.zeros(num_modes, dtype=int)
        self._max_trace = prior_variance * n

    def _size(self) -> int:
        """The number of features."""
        return self.axes + 1

    def _features(self, latents: np.ndarray, position: np.ndarray | None) -> np.ndarray:
        """`[u; 1]` per input, `(n, axes + 1)` (this model ignores `position`)."""
        latents = np.atleast_2d(np.asarray(latents, dtype=float))
        if latents.shape[-1] != self.axes:
            raise ValueError(f"inputs must have {self.axes} axes, got shape {latents.shape}")
        return np.concatenate([latents, np.ones((latents.shape[0], 1))], axis=1)

    def _check_mode(self, mode: int) -> None:
        if not 0 <= mode < self.num_modes:
            raise ValueError(f"mode must be in [0, {self.num_modes}), got {mode}")

    def predict(self, latents: np.ndarray, mode: int, position: np.ndarray | None = None) -> np.ndarray:
        """Expected motion `(n, dim)` of inputs `(n, axes)` (or one input `(axes,)`) in `mode`, given
        at the watched `position` (`(dim,)`; a model whose map does not depend on it ignores it)."""
        self._check_mode(mode)
        return self._features(latents, position) @ self.theta[mode]

    def update(
        self, latent: np.ndarray, mode: int, delta: np.ndarray, position: np.ndarray | None = None
    ) -> None:
        """Learn from one step: input `latent` in `mode`, given at the watched `position`, moved the
        watched point by `delta`.

        Non-finite samples are ignored (a person does not learn from a glitch).
        """
        self._check_mode(mode)
        phi = self._features(latent, position)[0]
        delta = np.asarray(delta, dtype=float).reshape(-1)
        if delta.shape != (self.dim,):
            raise ValueError(f"delta must have shape ({self.dim},), got {delta.shape}")
        if not (np.all(np.isfinite(phi)) and np.all(np.isfinite(delta))):
            return
        cov, lam = self.cov[mode], self.forgetting
        cov_phi = cov @ phi
        gain = cov_phi / (lam + phi @ cov_phi)
        self.theta[mode] += np.outer(gain, delta - phi @ self.theta[mode])
        cov = (cov - np.outer(gain, cov_phi)) / lam
        cov = 0.5 * (cov + cov.T)
        trace = np.trace(cov)
        if trace > self._max_trace:
            cov *= self._max_trace / trace
        self.cov[mode] = cov
        if np.any(np.asarray(latent, dtype=float) != 0.0):
            self.updates[mode] += 1

    def familiar(self, mode: int) -> bool:
        """Whether the person has tried `mode` enough to trust its model."""
        self._check_mode(mode)
        return bool(self.updates[mode] >= self.familiar_after)


class PositionalRLSInterfaceModel(RLSInterfaceModel):
    """Per-mode recursive least squares whose map is affine in the watched position (module docstring).

    Takes the arguments of `RLSInterfaceModel`; `predict` and `update` need the watched `position`.
    The first finite position given (to either) is the origin `x₀` of the position features, kept for
    good.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.origin: np.ndarray | None = None

    def _size(self) -> int:
        return (self.axes + 1) * (self.dim + 1)

    def _features(self, latents: np.ndarray, position: np.ndarray | None) -> np.ndarray:
        """`[u; 1] ⊗ [1; x − x₀]` per input, `(n, (axes + 1) (dim + 1))`."""
        inputs = super()._features(latents, None)
        if position is None:
            raise ValueError("this learner's map depends on the watched position: pass position=(dim,)")
        position = np.asarray(position, dtype=float).reshape(-1)
        if position.shape != (self.dim,):
            raise ValueError(f"position must have shape ({self.dim},), got {position.shape}")
        if self.origin is None and np.all(np.isfinite(position)):
            self.origin = position.copy()
        offset = position - (position if self.origin is None else self.origin)
        local = np.concatenate([[1.0], offset])
        return (inputs[:, :, None] * local[None, None, :]).reshape(len(inputs), -1)
