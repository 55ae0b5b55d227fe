"""Validation of the operator's interface learners on known interfaces (no robot, no learned model).

Compares `--env.operator.learner=linear` (one linear map per mode) with `positional` (that map affine
in the watched position) on interfaces with a fixed map (1-axis, 2-axis rotated and scaled, 2-mode
x-y then z as End-Effector teleoperation, a drift at rest) and on interfaces whose map rotates by an
angle that varies linearly with the position (`LinearInterface.twist`). Prints two tables:

1. One-step prediction error: each participant's expert (who knows the map) drives the interface to
   random goals; both learners, with that participant's memory, learn from the same stream (input
   given, watched position before and after), and each step is predicted before it is learned from.
   Error = ‖predicted − actual motion‖ / ‖actual motion‖, averaged over windows of steps.
2. Task success of the rational operator with each learner (and the expert for reference): done
   pressed within the tolerance, time, path length over the straight line; and the paired difference
   of time, positional minus linear (same participant, episode and goal), with its 95% interval.

    python scripts/operator_learner.py [--participants=10] [--episodes=5]
"""

import argparse

import numpy as np

from lerobot_latent.operators import ExpertOperatorConfig, RationalOperatorConfig
from lerobot_latent.operators.linear import LinearInterface, run_episode
from lerobot_latent.operators.rational import LEARNERS

STEP_S, TOL, SPEED, MAX_STEPS = 0.1, 0.02, 0.02, 400
#: Windows of the prediction stream, in steps with motion (each participant's stream: about 60-150).
WINDOWS = ((0, 10), (10, 30), (30, 60), (60, 10_000))


def _rotation(angle: float) -> np.ndarray:
    return np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])


FIXED = {
    "1-axis": LinearInterface([SPEED * np.array([[0.8], [0.6]])]),
    "2-axis": LinearInterface([SPEED * _rotation(2.0) @ np.diag([1.0, 0.6])]),
    "2-mode (End-Effector)": LinearInterface(
        [
            SPEED * np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]),
            SPEED * np.array([[0.0, 0.0]] * 2 + [[0.0, 1.0]]),
        ]
    ),
    "2-axis, drift at rest": LinearInterface([SPEED * np.eye(2)], bias=np.array([0.002, -0.001])),
}
ROTATING = {
    "rotating 4 rad/m in x": LinearInterface([SPEED * np.eye(2)], twist=4.0),
    "rotating 4 rad/m in x and y": LinearInterface([SPEED * np.eye(2)], twist=(4.0, 4.0)),
    "rotating 8 rad/m in x": LinearInterface([SPEED * np.eye(2)], twist=8.0),
}
INTERFACES = {**FIXED, **ROTATING}


def goal(interface: LinearInterface, rng: np.random.Generator) -> np.ndarray:
    """A random goal: up to 0.3 per axis (a 1-axis stick: along its line; z at least 0.1 away)."""
    dim = interface.maps[0].shape[0]
    if interface.axes == 1:
        direction = interface.maps[0][:, 0] / np.linalg.norm(interface.maps[0][:, 0])
        return direction * rng.choice([-1.0, 1.0]) * rng.uniform(0.1, 0.3)
    if dim == 3:
        return np.concatenate([rng.uniform(-0.3, 0.3, 2), rng.choice([-1.0, 1.0], 1) * rng.uniform(0.1, 0.3)])
    return rng.uniform(-0.3, 0.3, dim)


def episodes(cfg, interface: LinearInterface, seed: int, count: int):
    """`count` episodes of participant `seed` (one operator, learning across them) from the origin."""
    operator = cfg.make(interface.axes, interface.num_modes, seed, step_s=STEP_S)
    goals = np.random.default_rng(1000 + seed)
    for e in range(count):
        target = goal(interface, goals)
        yield (
            operator,
            run_episode(
                operator,
                interface,
                np.zeros_like(target),
                target,
                TOL,
                MAX_STEPS,
                np.random.default_rng([seed, e]),
                oracle=isinstance(cfg, ExpertOperatorConfig),
            ),
        )


def prediction_errors(interface: LinearInterface, participants: int, count: int) -> dict[str, np.ndarray]:
    """Per learner, the mean relative one-step error in each of `WINDOWS` (prequential, see above)."""
    sums = {name: np.zeros(len(WINDOWS)) for name in LEARNERS}
    counts = np.zeros(len(WINDOWS))
    cfg = ExpertOperatorConfig()
    for seed in range(participants):
        params = cfg.sample(seed)
        dim = interface.maps[0].shape[0]
        models = {
            name: model(
                interface.axes,
                dim,
                interface.num_modes,
                forgetting=params.forgetting(STEP_S),
                prior_variance=cfg.prior_variance,
            )
            for name, model in LEARNERS.items()
        }
        step = 0
        for _, ep in episodes(cfg, interface, seed, count):
            mode = 0
            for t, latent in enumerate(ep.latents[: len(ep.positions) - 1]):
                before, delta = ep.positions[t], ep.positions[t + 1] - ep.positions[t]
                if ep.buttons[t, 1] > 0:  # a mode press: the interface changed mode, nothing to learn
                    mode = (mode + 1) % interface.num_modes
                    continue
                size = np.linalg.norm(delta)
                if size > 1e-9:
                    window = next(i for i, (lo, hi) in enumerate(WINDOWS) if lo <= step < hi)
                    for name, model in models.items():
                        error = np.linalg.norm(model.predict(latent, mode, before)[0] - delta) / size
                        sums[name][window] += error
                    counts[window] += 1
                    step += 1
                for model in models.values():
                    model.update(latent, mode, delta, before)
    return {name: np.where(counts > 0, s / np.maximum(counts, 1), np.nan) for name, s in sums.items()}


def outcomes(cfg, interface: LinearInterface, participants: int, count: int) -> np.ndarray:
    """Per episode (participant-major): done within tolerance (0/1), time (s), path ratio."""
    rows = []
    for seed in range(participants):
        for _, ep in episodes(cfg, interface, seed, count):
            ok = ep.done_step is not None and ep.final_error <= TOL
            rows.append((ok, len(ep.latents) * STEP_S, ep.path_length / np.linalg.norm(ep.goal)))
    return np.array(rows, dtype=float)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--participants", type=int, default=10)
    parser.add_argument("--episodes", type=int, default=5)
    args = parser.parse_args()
    print(f"{args.participants} participants x {args.episodes} episodes, {1 / STEP_S:.0f} Hz, tol. {TOL}")
    windows = " | ".join(f"steps {lo}-{hi if hi < 10_000 else 'end'}" for lo, hi in WINDOWS)
    print("\nOne-step prediction error (relative), on the expert's stream\n")
    print(f"| interface | learner | {windows} |")
    print("|---|---|" + "---|" * len(WINDOWS))
    for name, interface in INTERFACES.items():
        for learner, errors in prediction_errors(interface, args.participants, args.episodes).items():
            cells = " | ".join("–" if np.isnan(e) else f"{e:.3f}" for e in errors)
            print(f"| {name} | {learner} | {cells} |")
    print("\nTask success (done within tolerance), time (s), path ratio; Δ time = positional - linear\n")
    print("| interface | operator | success | time (s) | path ratio | Δ time (s), 95% CI |")
    print("|---|---|---|---|---|---|")
    for name, interface in INTERFACES.items():
        rows = {
            n: outcomes(RationalOperatorConfig(learner=n), interface, args.participants, args.episodes)
            for n in LEARNERS
        }
        rows["expert"] = outcomes(ExpertOperatorConfig(), interface, args.participants, args.episodes)
        diff = rows["positional"][:, 1] - rows["linear"][:, 1]
        half = 1.96 * diff.std(ddof=1) / np.sqrt(len(diff))
        for label, r in rows.items():
            who = label if label == "expert" else f"rational, {label}"
            paired = f"{diff.mean():+.2f} [{diff.mean() - half:+.2f}, {diff.mean() + half:+.2f}]"
            extra = paired if label == "positional" else ""
            means = f"{r[:, 0].mean():.2f} | {r[:, 1].mean():.1f} | {r[:, 2].mean():.2f}"
            print(f"| {name} | {who} | {means} | {extra} |")


if __name__ == "__main__":
    main()
