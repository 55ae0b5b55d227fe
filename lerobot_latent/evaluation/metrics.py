"""The paper's dependent measures (§V "Dependent Measures") as plain array functions with known answers."""

from __future__ import annotations

import numpy as np


def linear_fit_r2(x: np.ndarray, y: np.ndarray) -> float:
    """R² of the least-squares line `y ≈ a·x + b` (consistency and scalability).

    Raises:
        ValueError: if the inputs differ in size, have fewer than 3 points, or `x` is constant.
    """
    x, y = np.ravel(x).astype(np.float64), np.ravel(y).astype(np.float64)
    if x.shape != y.shape or x.size < 3:
        raise ValueError(
            f"linear_fit_r2 needs two equally long series of ≥ 3 points, got {x.size}, {y.size}."
        )
    if np.ptp(x) == 0:
        raise ValueError("linear_fit_r2 needs at least two distinct x values.")
    slope, intercept = np.polyfit(x, y, 1)
    residual = np.sum((y - (slope * x + intercept)) ** 2)
    total = np.sum((y - y.mean()) ** 2)
    return 1.0 if total == 0 else float(1.0 - residual / total)


def line_angle_deg(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Angle in `[0°, 90°]` between the lines spanned by `u` and `v` (shape `(..., 2)`); the sign of a
    latent axis is arbitrary, so opposite directions count as parallel (disentanglement)."""
    u, v = np.asarray(u, dtype=np.float64), np.asarray(v, dtype=np.float64)
    norms = np.linalg.norm(u, axis=-1) * np.linalg.norm(v, axis=-1)
    if np.any(norms == 0):
        raise ValueError("line_angle_deg is undefined for a zero direction.")
    cosine = np.clip(np.abs(np.sum(u * v, axis=-1)) / norms, 0.0, 1.0)
    return np.degrees(np.arccos(cosine))


def path_length(points: np.ndarray) -> np.ndarray:
    """Length of polylines `(..., T, 2)`: the sum of their segment lengths."""
    return np.linalg.norm(np.diff(np.asarray(points, dtype=np.float64), axis=-2), axis=-1).sum(-1)


def summarize(values: list[float] | np.ndarray) -> dict[str, float | int]:
    """`{"mean", "std", "n"}` of independent replicates (population SD, 0 for one replicate)."""
    values = np.asarray(values, dtype=np.float64)
    if values.size == 0:
        raise ValueError("summarize needs at least one value.")
    return {"mean": float(values.mean()), "std": float(values.std()), "n": int(values.size)}
