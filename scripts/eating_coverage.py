"""How far the eating study's cVAE trials go from the demonstrated states, by trial outcome and operator.

Reuses a finished study's Feed demonstrations and cVAE (`--study_dir`, the `--output_dir` of
`lerobot-latent-study --study=eating`), runs the cVAE condition again with one operator type (the same
participants and trial seeds as the study), and measures every recorded trial's robot states (the 7 arm
joints the cVAE is conditioned on, rad) against the demonstrations: the distance of each state to its
nearest demonstrated state. The scale is the demonstrations' own spacing: each demonstrated state's
distance to the nearest state of *another* demonstration (its 95th percentile is the "covered" radius).

    python scripts/eating_coverage.py --study_dir=DIR --operator=rational [--participants=10 --trials=5]

Prints a table (failed against successful trials) and writes `coverage_<operator>.json` in the study dir.
`--trials_json=FILE` measures the cVAE trials that `scripts/eating_conditions.py --condition=cvae` saved
instead of running them again.
"""

import argparse
import json
from pathlib import Path

import numpy as np
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import OBS_STATE
from scipy.spatial import cKDTree

from lerobot_latent.foundations.operator_contract import OperatorConfig, default_operator_config
from lerobot_latent.studies.eating import condition_operator, feed_env_config
from lerobot_latent.studies.rollouts import Trial, run_condition
from lerobot_latent.training.data import load_columns

#: The arm joints of the Feed state (the gripper opening is constant while the fork is held).
ARM = slice(0, 7)


def demonstration_spacing(states: np.ndarray, episodes: np.ndarray) -> np.ndarray:
    """Each demonstrated state's distance to the nearest state of another demonstration."""
    distances = np.empty(len(states))
    for episode in np.unique(episodes):
        inside = episodes == episode
        distances[inside] = cKDTree(states[~inside]).query(states[inside])[0]
    return distances


def trial_coverage(tree: cKDTree, states: np.ndarray, radius: float, early_steps: int) -> dict:
    """A trial's distances to the nearest demonstrated state: median, max, share of steps beyond `radius`
    (over the trial, and over its first `early_steps` steps, which every trial has), and the per-step
    distances."""
    distances = tree.query(states[:, ARM])[0]
    return {
        "median": float(np.median(distances)),
        "max": float(distances.max()),
        "outside": float(np.mean(distances > radius)),
        "outside_early": float(np.mean(distances[:early_steps] > radius)),
        "distances": np.round(distances, 5).tolist(),
    }


def summary(rows: list[dict]) -> str:
    """Mean of each measure over the rows, as table cells."""
    if not rows:
        return "–"
    keys = ("median", "max", "outside", "outside_early")
    return " | ".join(f"{np.mean([row[key] for row in rows]):.3g}" for key in keys)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--study_dir", type=Path, required=True)
    parser.add_argument("--operator", default="rational", help="operator type (rational or expert)")
    parser.add_argument("--participants", type=int, default=10)
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--familiarization", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--trials_json", type=Path, help="measure these cVAE trials instead of running them")
    parser.add_argument("--early_s", type=float, default=1.5, help="the early window of every trial, s")
    args = parser.parse_args()
    torch.set_num_threads(1)
    root, cvae = args.study_dir / "datasets" / "robosuite_feed", args.study_dir / "models" / "cvae"
    for path in (root, cvae):
        if not path.is_dir():
            parser.error(
                f"--study_dir={args.study_dir} has no {path.relative_to(args.study_dir)}: pass the "
                "--output_dir of a finished eating study"
            )
    default_operator_config()  # registers the operator types
    operator = condition_operator(OperatorConfig.get_choice_class(args.operator)(), cvae)

    dataset = LeRobotDataset("local/robosuite_feed", root=root)
    columns = load_columns(dataset, [OBS_STATE, "episode_index"])
    states = columns[OBS_STATE].double().numpy()[:, ARM]
    spacing = demonstration_spacing(states, columns["episode_index"].numpy().ravel())
    radius = float(np.quantile(spacing, 0.95))
    tree = cKDTree(states)

    env_cfg = feed_env_config(operator, num_modes=1, axes=2)
    if args.trials_json is None:
        trials = run_condition(env_cfg, cvae, args.participants, args.familiarization, args.trials, args.seed)
    else:  # the cVAE trials `scripts/eating_conditions.py --condition=cvae` ran
        rows = json.loads(args.trials_json.read_text())
        trials = [
            Trial(**{**r, "path": np.asarray(r["path"]), "robot_states": np.asarray(r["robot_states"])})
            for r in rows
        ]
    early_steps = max(1, round(args.early_s * env_cfg.fps))
    rows = [
        {
            "participant": t.participant,
            "success": t.success,
            "completion_time_s": t.completion_time_s,
            **trial_coverage(tree, t.robot_states, radius, early_steps),
        }
        for t in trials
    ]
    result = {
        "operator": args.operator,
        "demonstration_spacing": {"median": float(np.median(spacing)), "p95": radius},
        "successes": sum(row["success"] for row in rows),
        "trials": rows,
    }
    (args.study_dir / f"coverage_{args.operator}.json").write_text(json.dumps(result, indent=2))
    print(
        f"operator {args.operator}: {result['successes']}/{len(rows)} successes; demonstration spacing "
        f"median {np.median(spacing):.3g} rad, p95 {radius:.3g} rad (the covered radius)"
    )
    print(
        "| trials | n | nearest demonstrated state (rad): median | max | share of steps beyond p95 | "
        f"the same in the first {args.early_s:g} s |"
    )
    print("|---|---|---|---|---|---|")
    for label, outcome in (("successful", True), ("failed", False)):
        chosen = [row for row in rows if row["success"] == outcome]
        print(f"| {label} | {len(chosen)} | {summary(chosen)} |")


if __name__ == "__main__":
    main()
