"""Benchmark the real-time decode path on one CPU thread.

Prints p50/p99 latency of `LatentController.step` next to, from the same run, an eager-torch loop like
the original authors' (tensor from NumPy, cat, decoder, back to NumPy) and LeRobot's
preprocessor → `select_action` → postprocessor pipeline (batch 1), each for the previous code (the
reference commit, `reference_code.py`) and the current code, in alternating rounds of one run (the
medians over the rounds), with the targets: `LatentController.step` p50 ≤ 12 µs and p99 ≤ 30 µs, the
LeRobot pipeline p50 ≤ 250 µs.

    python scripts/bench_control.py [--checkpoint=PATH] [--calls=20000] [--rounds=5] [--guard]
        [--reference=COMMIT|none]
    python scripts/bench_control.py --smoke    # tiny sizes (seconds), as CI runs it: not a measurement

`--guard` adds `guard_rows` (current code, this process): the same step with the guard (docs/guard.md),
target p99 ≤ 100 µs.
"""

import argparse
import copy
import os
import tempfile
import time
from collections.abc import Callable

import numpy as np
import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.policies.factory import make_pre_post_processors
from reference_code import REFERENCE_COMMIT, Versions

from lerobot_latent import LatentController
from lerobot_latent.checkpoints.latent_checkpoint import load_checkpoint
from lerobot_latent.policies.latent_action import LatentActionConfig, LatentActionPolicy

#: The paths timed, ours first and the baselines beside it (what the smoke test looks for in the output).
FIGURES = (
    "LatentController.step (ours)",
    "eager torch decoder loop (baseline)",
    "LeRobot pre → select_action → post",
)
#: Each path's targets (p50, p99) in µs; None: no target.
TARGETS = dict(zip(FIGURES, ((12.0, 30.0), (None, None), (250.0, None)), strict=True))
#: What `--smoke` changes (flags given explicitly still win): the current code alone, one short round.
SMOKE = {"calls": 200, "rounds": 1, "reference": "none"}


def paper_size_checkpoint(directory: str) -> str:
    """A cVAE with the paper's decoder size (3 linear layers of width 30) for a 5-joint arm."""
    config = LatentActionConfig(
        model="cvae",
        input_features={"observation.state": PolicyFeature(type=FeatureType.STATE, shape=(5,))},
        output_features={"action": PolicyFeature(type=FeatureType.ACTION, shape=(5,))},
    )
    policy = LatentActionPolicy(config)
    ones = torch.ones(5)
    stats = {
        "observation.state": {"mean": 0.1 * ones, "std": ones},
        "action": {"mean": 0.0 * ones, "std": 0.2 * ones, "min": -ones, "max": ones},
    }
    pre, post = make_pre_post_processors(config, dataset_stats=stats)
    for item in (policy, pre, post):
        item.save_pretrained(directory)
    return directory


def latencies_us(fn: Callable[[], object], calls: int) -> np.ndarray:
    for _ in range(min(1000, calls)):
        fn()
    out = np.empty(calls)
    clock = time.perf_counter_ns
    for i in range(calls):
        start = clock()
        fn()
        out[i] = clock() - start
    return out / 1000.0


def guard_rows(calls: int) -> list[tuple[str, np.ndarray]]:
    """`LatentController.step` of one paper-size cVAE (5-joint planar arm, 2-axis stick) without and with
    the guard, timed in this run: the guard's familiarity model holds 4,800 states (80 episodes of 60
    frames, the eating study's size), its fallbacks at a familiar state (α = 1) and a far one (α = 0)."""
    rng = np.random.default_rng(0)
    steps = rng.normal(0, 0.02, (80, 60, 5)).cumsum(axis=1) + rng.normal(0, 0.3, (80, 1, 5))
    states, episodes = steps.reshape(-1, 5), np.repeat(np.arange(80), 60)
    ones = torch.ones(5)
    stats = {
        "observation.state": {"mean": torch.tensor(states.mean(0)).float(), "std": ones},
        "action": {"mean": 0.0 * ones, "std": 0.2 * ones, "min": -ones, "max": ones},
    }
    features = {
        "input_features": {"observation.state": PolicyFeature(type=FeatureType.STATE, shape=(5,))},
        "output_features": {"action": PolicyFeature(type=FeatureType.ACTION, shape=(5,))},
    }
    guards = {
        "off": {},
        "end_effector": {"guard_robot": "planar"},
        "return": {"guard_task": "planar_sine"},
    }
    controllers = {}
    with tempfile.TemporaryDirectory() as tmp:
        for guard, fields in guards.items():
            config = LatentActionConfig(model="cvae", latent_dim=2, guard=guard, **fields, **features)
            torch.manual_seed(0)  # the same decoder weights for every guard
            policy = LatentActionPolicy(config, dataset_stats=stats)
            if guard != "off":
                policy.fit_guard(states, episodes)
            pre, post = make_pre_post_processors(config, dataset_stats=stats)
            for item in (policy, pre, post):
                item.save_pretrained(f"{tmp}/{guard}")
            controllers[guard] = LatentController.from_checkpoint(load_checkpoint(f"{tmp}/{guard}"))
    z, buttons = np.array([0.5, -0.3]), np.zeros(3)
    # A new state every call: back and forth along one training episode with noise (a continuous path
    # at the data's speed, 0.02 per joint and step; α = 1 throughout), and the same path shifted far from
    # the data (α = 0).
    episode = states[episodes == 70]
    walk = np.concatenate([episode, episode[::-1]]) + rng.normal(0, 0.01, (2 * len(episode), 5))
    paths = {"α = 1": walk, "α = 0": walk + 1.5}
    rows = [("guard off (same run)", timed(lambda q: controllers["off"].step(z, q), walk, calls))]
    for guard in ("end_effector", "return"):
        for name, path in paths.items():
            for label, controller in (
                ("", controllers[guard]),
                (" (871e899)", reference(controllers[guard])),
            ):
                controller.reset()
                rows.append(
                    (
                        f"guard={guard}, {name}{label}",
                        timed(lambda q, c=controller: c.step(z, q, buttons=buttons), path, calls),
                    )
                )
    return rows


def timed(fn: Callable[[np.ndarray], object], path: np.ndarray, calls: int) -> np.ndarray:
    """`latencies_us` of `fn` on the states of `path` in turn."""
    states = iter(np.tile(path, (-(-(calls + 1000) // len(path)), 1)))
    return latencies_us(lambda: fn(next(states)), calls)


def reference(controller: LatentController) -> LatentController:
    """The same controller running the guard code of commit 871e899 (the batch `Guard.step` with
    SciPy's k-d tree query per step and the batch `joint_actions`), for the comparison in this run."""
    guard = copy.copy(controller._guard)
    guard.familiarity = copy.copy(guard.familiarity)
    familiarity = guard.familiarity

    def nearest_one(state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if not np.isfinite(state.dot(state)):
            return np.array([np.inf]), state[None].copy()
        distances, index = familiarity.tree.query(
            (state - familiarity.mean) / familiarity.std, k=familiarity.k
        )
        index = index if familiarity.k == 1 else index[0]
        return np.array([np.mean(distances) / familiarity.scale]), familiarity.states[index][None]

    familiarity._nearest_one = nearest_one
    old = copy.copy(controller)
    old._guard = guard

    def guard_step(z, q, buttons, finite):
        buttons = np.zeros(3) if buttons is None else np.nan_to_num(np.asarray(buttons, dtype=np.float64))
        stick = z if finite else np.zeros(len(z))
        state = q if finite else np.zeros(len(q))
        alpha, fallback = guard.step(stick[None], buttons[None], state[None], np.array([finite]))
        old.guard_alpha = float(alpha[0])
        return old.guard_alpha, fallback[0]

    old._guard_step = guard_step
    return old


_paths: dict[str, tuple[Callable[[], object], int]] = {}


def setup(checkpoint_path: str, calls: int) -> str:
    """Load the checkpoint and build the three timed paths (in this process); returns the decoder."""
    torch.set_num_threads(1)
    checkpoint = load_checkpoint(checkpoint_path)
    controller = LatentController.from_checkpoint(checkpoint)
    policy, config = checkpoint.policy, checkpoint.policy.config
    rng = np.random.default_rng(0)
    q = rng.normal(size=config.condition_dim)
    z = np.full(config.latent_dim, 0.5)

    decoder = policy.model.decoder

    def eager_torch() -> np.ndarray:
        with torch.no_grad():
            x = torch.cat((torch.FloatTensor(z), torch.FloatTensor(q)), 0)
            return decoder(x).numpy()

    def lerobot_pipeline() -> torch.Tensor:
        batch = checkpoint.preprocessor(
            {
                "observation.state": torch.from_numpy(q).float(),
                "observation.latent": torch.from_numpy(z).float(),
            }
        )
        return checkpoint.postprocessor(policy.select_action(batch))

    _paths.update(
        {
            "LatentController.step (ours)": (lambda: controller.step(z, q), calls),
            "eager torch decoder loop (baseline)": (eager_torch, calls),
            "LeRobot pre → select_action → post": (lerobot_pipeline, max(calls // 10, 100)),
        }
    )
    return f"{config.model}, {config.num_layers} linear layers of width {config.hidden_dim}, 1 thread"


def percentiles(name: str) -> tuple[float, float]:
    """p50 and p99 (µs) of one round of `name`'s calls."""
    fn, calls = _paths[name]
    values = latencies_us(fn, calls)
    return float(np.percentile(values, 50)), float(np.percentile(values, 99))


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--checkpoint", help="latent_action pretrained_model folder (default: paper-size cVAE)"
    )
    parser.add_argument("--calls", type=int, default=20_000)
    parser.add_argument("--rounds", type=int, default=5, help="alternating rounds per version")
    parser.add_argument(
        "--reference", default=REFERENCE_COMMIT, help="commit of the previous code ('none': skip it)"
    )
    parser.add_argument("--guard", action="store_true", help="also time the guarded step (guard_rows)")
    parser.add_argument("--smoke", action="store_true", help=f"tiny sizes for CI: {SMOKE}")
    if parser.parse_args().smoke:
        parser.set_defaults(**SMOKE)
    args = parser.parse_args()
    reference = None if args.reference == "none" else args.reference

    with tempfile.TemporaryDirectory() as tmp, Versions("bench_control", reference) as versions:
        path = args.checkpoint or paper_size_checkpoint(tmp)
        described = versions.call_all("setup", path, args.calls)["current"]
        print(f"load average at start: {os.getloadavg()[0]:.2f}")
        rows = {name: versions.interleaved("percentiles", name, rounds=args.rounds) for name in TARGETS}
        print(f"load average at end: {os.getloadavg()[0]:.2f}")
    print(f"decoder: {described}; medians over {args.rounds} alternating rounds per version")
    if reference:
        print(f"previous code: commit {reference}")
    labels = list(next(iter(rows.values())))
    header = "".join(f" {label + ' p50':>13s} {label + ' p99':>13s}" for label in labels)
    print(f"{'path µs':38s}{header}   target p50 / p99")
    for name, results in rows.items():
        cells = "".join(
            f" {np.median([r[i] for r in results[label]]):13.1f}" for label in labels for i in (0, 1)
        )
        target = " / ".join("-" if t is None else f"≤ {t:g}" for t in TARGETS[name])
        print(f"{name:38s}{cells}   {target}")
    if args.guard:
        torch.set_num_threads(1)
        header = "guarded step µs (871e899: the old guard code)"
        print(f"\n{header:40s} {'p50':>9s} {'p99':>9s}   target p99 ≤ 100")
        for name, values in guard_rows(args.calls):
            print(f"{name:40s} {np.percentile(values, 50):9.1f} {np.percentile(values, 99):9.1f}")


if __name__ == "__main__":
    main()
