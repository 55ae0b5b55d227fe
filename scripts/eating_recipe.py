"""The eating study's cVAE under several training recipes and operators, the same demonstrations and the
same participants for every cell: the rows of the causal table (docs/studies.md).

One Feed dataset is recorded (`--seed`), one aligned cVAE is trained per recipe on it, and the study's
cVAE condition runs each with every operator (participants `seed`, `seed + 1`, ...; the study's own
population starts at 0, so `--seed=1000` is a validation population disjoint from it). Per cell: done
pressed and reached the morsel, each with its 95% Wilson interval, and the mean completion time.

Recipes: `today` (the demonstrations as recorded), `relabel` (noisy-state relabeling,
`--relabel_copies`, `--relabel_sigma`, `--relabel_horizon`), `coverage` (a second dataset, recorded from
perturbed starts with DART-style noise: `--start_noise`, `--dart_noise`), `coverage_relabel` (both),
`harmonic` (the HARMONIC-style dataset, the paper's own protocol: the kept trials of a separate simulated
population, participants `--harmonic_seed` ... (2000 ...), using the four shared-autonomy levels,
`lerobot_latent.studies.harmonic`) and `harmonic_relabel` (that dataset with relabeling).
Operators: `rational` (the learning operator), `expert` (the population expert) and `noise_free` (the
deterministic noise-free expert).

    PYTHONPATH=. python scripts/eating_recipe.py --output_dir=outputs/eating_recipe --seed=1000
    PYTHONPATH=. python scripts/eating_recipe.py --output_dir=outputs/eating_harmonic --seed=1000 \
        --recipes=harmonic,harmonic_relabel
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
from pathlib import Path

os.environ.setdefault("PYNPUT_BACKEND", "dummy")
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from lerobot.utils.constants import OBS_STATE  # noqa: E402

import lerobot_policy_latent_action  # noqa: E402, F401  (registers the policies and env types)
from lerobot_latent.operators.configuration_rational import (  # noqa: E402
    ExpertOperatorConfig,
    RationalOperatorConfig,
)
from lerobot_latent.runtime.decoder import LatentDecoder  # noqa: E402
from lerobot_latent.studies.demonstrations import record_demonstrations, save_checkpoint  # noqa: E402
from lerobot_latent.studies.eating import (  # noqa: E402
    EatingSettings,
    assist_checkpoints,
    condition_operator,
    feed_env_config,
    harmonic_demonstrations,
)
from lerobot_latent.studies.harmonic import HarmonicSettings  # noqa: E402
from lerobot_latent.studies.rollouts import run_condition  # noqa: E402
from lerobot_latent.studies.statistics import rate_cell, success_interval  # noqa: E402
from lerobot_latent.tasks.robosuite import RobosuiteFeedConfig  # noqa: E402
from lerobot_latent.training.data import load_columns  # noqa: E402
from lerobot_latent.training.stick_alignment import ALIGNMENT_TASKS, align  # noqa: E402
from lerobot_latent.training.trainer import train_latent_policy  # noqa: E402

RECIPES = ("today", "relabel", "coverage", "coverage_relabel", "harmonic", "harmonic_relabel")
OPERATORS = {
    "rational": lambda: RationalOperatorConfig(),
    "expert": lambda: ExpertOperatorConfig(),
    "noise_free": lambda: ExpertOperatorConfig(noise_free=True),
}


def train_cvae(dataset, recipe: str, args: argparse.Namespace, path: Path) -> Path:
    """Train and align the study's cVAE with `recipe` on `dataset`; save it at `path`."""
    copies = args.relabel_copies if recipe.endswith("relabel") else 0
    settings = EatingSettings(
        relabel_copies=copies, relabel_sigma=args.relabel_sigma, relabel_horizon=args.relabel_horizon
    )
    config = settings.cvae_config()
    result = train_latent_policy(config, dataset, steps=args.train_steps, seed=args.seed)
    env = RobosuiteFeedConfig().make_env().unwrapped
    decoder = LatentDecoder(result.policy, result.preprocessor, result.postprocessor, env.max_joint_velocity)
    states = load_columns(dataset, [OBS_STATE])[OBS_STATE]
    picks = np.linspace(0, len(states) - 1, min(500, len(states))).round().astype(int)
    align(decoder, env, states[picks].double().numpy(), ALIGNMENT_TASKS["robosuite_feed"], 1 / 20)
    env.close()
    return save_checkpoint(result, path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output_dir", type=Path, required=True)
    parser.add_argument("--seed", type=int, default=1000, help="data, training and first participant")
    parser.add_argument("--participants", type=int, default=5)
    parser.add_argument("--trials", type=int, default=4)
    parser.add_argument("--familiarization", type=int, default=3)
    parser.add_argument("--demonstrations", type=int, default=40)
    parser.add_argument("--train_steps", type=int, default=5000)
    parser.add_argument("--recipes", default="today,relabel")
    parser.add_argument("--operators", default="rational,expert,noise_free")
    parser.add_argument("--relabel_copies", type=int, default=5)
    parser.add_argument("--relabel_sigma", type=float, default=0.05)
    parser.add_argument("--relabel_horizon", type=int, default=5)
    parser.add_argument("--start_noise", type=float, default=0.05, help="coverage data: start noise, rad")
    parser.add_argument("--dart_noise", type=float, default=0.03, help="coverage data: DART noise, rad/s")
    parser.add_argument("--harmonic_seed", type=int, default=2000, help="HARMONIC data: first participant")
    parser.add_argument(
        "--harmonic_participants", type=int, default=2, help="HARMONIC data: 2 × 4 levels × 5 = 40 trials"
    )
    parser.add_argument("--harmonic_familiarization", type=int, default=3)
    parser.add_argument("--harmonic_trials", type=int, default=5)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    harmonic = HarmonicSettings(
        args.harmonic_seed, args.harmonic_participants, args.harmonic_familiarization, args.harmonic_trials
    )
    try:
        harmonic.validate("harmonic")
        harmonic.check_disjoint(
            range(args.seed, args.seed + args.participants), "harmonic", "the validation population"
        )
    except ValueError as error:
        parser.error(str(error).replace("--harmonic.", "--harmonic_"))
    for name in args.operators.split(","):
        if name not in OPERATORS:
            parser.error(f"--operators: unknown operator {name!r}; use some of {', '.join(OPERATORS)}")
    torch.set_num_threads(1)
    start = time.perf_counter()
    recipes = args.recipes.split(",")
    for recipe in recipes:
        if recipe not in RECIPES:
            parser.error(f"--recipes: unknown recipe {recipe!r}; use some of {', '.join(RECIPES)}")
    rows, results = [], {"args": {k: str(v) for k, v in vars(args).items()}, "cells": {}}
    for recipe in recipes:
        coverage = recipe.startswith("coverage")
        if recipe.startswith("harmonic"):
            checkpoints = assist_checkpoints(args.output_dir, RationalOperatorConfig())
            time_limit_s = EatingSettings().time_limit_s
            dataset = harmonic_demonstrations(args.output_dir, checkpoints, harmonic, time_limit_s)
        else:
            dataset = record_demonstrations(
                args.output_dir,
                "robosuite_feed_coverage" if coverage else "robosuite_feed",
                RobosuiteFeedConfig(start_noise=args.start_noise if coverage else 0.0),
                args.demonstrations,
                args.seed,
                args.workers,
                dart_noise=args.dart_noise if coverage else 0.0,
            )
        path = train_cvae(dataset, recipe, args, args.output_dir / "models" / recipe)
        for name in args.operators.split(","):
            operator = condition_operator(OPERATORS[name](), path)
            env_cfg = feed_env_config(operator, num_modes=1, axes=2)
            trials = run_condition(
                env_cfg, path, args.participants, args.familiarization, args.trials, start_seed=args.seed
            )
            done = success_interval([t.success for t in trials])
            reached = success_interval([t.reached for t in trials])
            seconds = float(np.mean([t.completion_time_s for t in trials]))
            results["cells"][f"{recipe}/{name}"] = {"done": done, "reached": reached, "time_s": seconds}
            rows.append(f"| {recipe} | {name} | {rate_cell(done)} | {rate_cell(reached)} | {seconds:.1f} |")
            print(rows[-1], flush=True)
    results["wall_s"] = time.perf_counter() - start
    table = "\n".join(
        [
            "| recipe | operator | done pressed | reached the morsel | time (s) |",
            "|---|---|---|---|---|",
            *rows,
        ]
    )
    (args.output_dir / "results.md").write_text(table + f"\n\nwall {results['wall_s']:.0f} s\n")
    (args.output_dir / "results.json").write_text(json.dumps(results, indent=2, default=dataclasses.asdict))
    print(table)


if __name__ == "__main__":
    main()
