"""Run the eating study's conditions one process each, from a study's checkpoints, and summarize them.

`lerobot-latent-study` runs its five conditions one after the other and writes its results at the end.
On a loaded machine this script runs them as separate processes that can run side by side, from the
checkpoints a study (or an interrupted one) has already made (`--study_dir`: its `--output_dir`, with
`models/<condition>`), with the study's own participants, trial seeds and measures:

    python scripts/eating_conditions.py --study_dir=DIR --operator=expert --condition=cvae
    python scripts/eating_conditions.py --study_dir=DIR --operator=expert --summarize=true

Each run writes `conditions/<operator>/<condition>.json` (the trials' measures); `--summarize` writes
`conditions/<operator>/results.md` and `results.json` as the study does (the table, and the t-tests of
High Assist against cVAE).
"""

import argparse
import dataclasses
import json
from pathlib import Path

import torch

from lerobot_latent.foundations.operator_contract import OperatorConfig, default_operator_config
from lerobot_latent.policies.shared_autonomy import SharedAutonomyConfig
from lerobot_latent.studies.eating import CONDITIONS, EatingSettings, condition_operator, feed_env_config
from lerobot_latent.studies.rollouts import Trial, run_condition
from lerobot_latent.studies.study import results_markdown, results_of


def run(args: argparse.Namespace, folder: Path) -> None:
    """One condition, written to `folder/<condition>.json`."""
    default_operator_config()  # registers the operator types
    path = args.study_dir / "models" / args.condition
    if not path.is_dir():
        raise FileNotFoundError(f"--study_dir={args.study_dir} has no models/{args.condition}.")
    settings = EatingSettings()
    num_modes = 1 if args.condition == "cvae" else len(SharedAutonomyConfig().modes)
    operator = condition_operator(OperatorConfig.get_choice_class(args.operator)(), path)
    env_cfg = feed_env_config(operator, num_modes, settings.latent_dim, settings.time_limit_s)
    trials = run_condition(env_cfg, path, args.participants, args.familiarization, args.trials, args.seed)
    # The cVAE's robot states are kept for `scripts/eating_coverage.py --trials_json=...`.
    keep_states = args.condition == "cvae"
    rows = [
        {f.name: getattr(t, f.name) for f in dataclasses.fields(t) if f.name not in ("path", "robot_states")}
        | {"path": t.path.tolist(), "robot_states": t.robot_states.tolist() if keep_states else []}
        for t in trials
    ]
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{args.condition}.json").write_text(json.dumps(rows))
    print(f"{args.condition}: {sum(t.success for t in trials)}/{len(trials)} successes")


def summarize(args: argparse.Namespace, folder: Path) -> None:
    """The study's table and t-tests from the per-condition files."""
    import numpy as np

    trials = {}
    for condition in CONDITIONS:
        rows = json.loads((folder / f"{condition}.json").read_text())
        trials[condition] = [
            Trial(**{**row, "path": np.asarray(row["path"]), "robot_states": np.asarray(row["robot_states"])})
            for row in rows
        ]
    results = results_of(trials)
    header = (
        f"# The eating study, operator `{args.operator}`, one process per condition "
        f"(`scripts/eating_conditions.py`): {args.participants} participants × {args.trials} trials after "
        f"{args.familiarization} familiarization trials."
    )
    markdown = results_markdown(results, trials, header)
    (folder / "results.json").write_text(json.dumps(results, indent=2))
    (folder / "results.md").write_text(markdown)
    print(markdown)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--study_dir", type=Path, required=True)
    parser.add_argument("--operator", default="rational", help="operator type (rational or expert)")
    parser.add_argument("--condition", choices=CONDITIONS)
    parser.add_argument("--summarize", default="false", choices=("true", "false"))
    parser.add_argument("--participants", type=int, default=EatingSettings.participants)
    parser.add_argument("--trials", type=int, default=EatingSettings.trials)
    parser.add_argument("--familiarization", type=int, default=EatingSettings.familiarization)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    folder = args.study_dir / "conditions" / args.operator
    if args.summarize == "true":
        summarize(args, folder)
    elif args.condition is None:
        parser.error("pass --condition=<one of the study's conditions> or --summarize=true")
    else:
        run(args, folder)


if __name__ == "__main__":
    main()
