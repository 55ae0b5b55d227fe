"""What the simulated participants do with the grasp study's 1-DoF cVAE stick, from a study's checkpoint.

    python scripts/grasp_stick.py --study_dir=DIR [--object=drill] [--participants=2] [--trials=2]

Runs the study's cVAE condition again (`models/<object>/cvae`, the study's participants, trial seeds and
`GraspSettings` defaults for the trial length and styles, `--time_limit_s` to change it) and prints, per
recorded trial: the intended and achieved style, whether the object was ever grasped, the largest lift,
and the stick: its mean and SD, the share of steps at rest (|z| < 0.05), of steps within 0.1 of the
trial's median input (a held stick would be 100%), and the sign changes per second.
"""

import argparse
from pathlib import Path

import numpy as np
import torch

from lerobot_latent.foundations.operator_contract import OperatorConfig, default_operator_config
from lerobot_latent.studies import rollouts
from lerobot_latent.studies.grasp import GraspSettings, grasp_env_config


def main() -> None:
    formatter = argparse.RawDescriptionHelpFormatter
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=formatter)
    parser.add_argument("--study_dir", type=Path, required=True)
    parser.add_argument("--object", default="drill")
    parser.add_argument("--operator", default="rational")
    parser.add_argument("--participants", type=int, default=2)
    parser.add_argument("--familiarization", type=int, default=0)
    parser.add_argument("--trials", type=int, default=2)
    parser.add_argument("--styles", type=int, default=4)
    parser.add_argument("--time_limit_s", type=float, default=GraspSettings.time_limit_s)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    path = args.study_dir / "models" / args.object / "cvae"
    if not path.is_dir():
        raise FileNotFoundError(f"--study_dir={args.study_dir} has no models/{args.object}/cvae.")
    default_operator_config()  # registers the operator types
    operator = OperatorConfig.get_choice_class(args.operator)()
    settings = GraspSettings(objects=[args.object], styles=args.styles, time_limit_s=args.time_limit_s)
    env_cfg = grasp_env_config(args.object, operator, 1, 1, settings)
    records = {}
    measure = rollouts.measure

    def keep(record, dt):  # the record's stick trace, which a `Trial` does not keep
        trial = measure(record, dt)
        records[id(trial)] = np.asarray(record.latent)[1:, 0]
        return trial

    rollouts.measure = keep
    trials = rollouts.run_condition(
        env_cfg, path, args.participants, args.familiarization, args.trials, start_seed=args.seed
    )
    print(
        "| participant | intended | achieved | grasped | max lift (m) | stick mean | stick SD | at rest | "
        "within 0.1 of median | sign changes / s |"
    )
    print("|---" * 10 + "|")
    for trial in trials:
        z = records[id(trial)]
        grasped, lift = trial.metrics_max.get("grasped"), trial.metrics_max.get("lift", 0.0)
        moving = z[np.abs(z) >= 0.05]
        flips = np.count_nonzero(np.diff(np.sign(moving))) / trial.completion_time_s if len(moving) else 0.0
        print(
            f"| {trial.participant} | {trial.goal[0]:+.2f} | {trial.metrics['achieved_style']:+.2f} | "
            f"{'yes' if grasped else 'no'} | {lift:.3f} | "
            f"{z.mean():+.2f} | {z.std():.2f} | {np.mean(np.abs(z) < 0.05):.0%} | "
            f"{np.mean(np.abs(z - np.median(z)) <= 0.1):.0%} | {flips:.1f} |"
        )


if __name__ == "__main__":
    main()
