"""`lerobot-latent-reproduce`: the paper's simulation study (§V) end to end, by one command.

Example:
    lerobot-latent-reproduce --output_dir=outputs/reproduce
    lerobot-latent-reproduce --output_dir=outputs/reproduce_quick --quick=true

Records every task once, trains each model type with `--seeds` seeds on it (in `--workers` processes),
evaluates accuracy, controllability, consistency, disentanglement and reach, and writes `results.json`
(`task → model → metric → {mean, std, n}`), `results.md` (measured next to the paper's values), `run.json`
(settings and timings) and one PNG figure per task; `measured.jsonl` collects every model's measures as
its job finishes. Seed 0 of every model is kept under `models/`. Reach is also trained and measured with
the paper's style latent (`--reach_style`, on by default: `planar_reach (style latent)` in the results,
its measures in `measured_reach_style.jsonl`, its checkpoints under `models/planar_reach_style_latent/`).
"""

import dataclasses
import json
import logging
import math
import os
import resource
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import datasets
from lerobot.configs import parser

from lerobot_latent.evaluation.evaluate import EvalSettings
from lerobot_latent.evaluation.figures import make_figures
from lerobot_latent.evaluation.paper import PAPER
from lerobot_latent.evaluation.pipeline import (
    Job,
    Measured,
    TrainSettings,
    aggregate,
    dataset_root,
    episodes_for,
    record_tasks,
    run_jobs,
)
from lerobot_latent.evaluation.report import METRICS, results_markdown, results_table
from lerobot_latent.evaluation.tasks import TASKS
from lerobot_latent.foundations.cli import InputMissingError, fresh_output_dir, run_cli
from lerobot_latent.policies.latent_action.configuration_latent_action import MODELS
from lerobot_latent.training.data import check_dataset_root

#: What `--quick` changes (only where the flag is still at its default).
QUICK = {"seeds": 3, "num_pairs": 3000, "steps": 1000, "control_pairs": 200}
#: The Reach models with the style latent (`--reach_style`) in `results.json` and `results.md`.
REACH_STYLE = "planar_reach (style latent)"
#: The style latent's decoder settings: the paper's decoder and loss (f(z, s) as is, no proportionality
#: term), under which a z held for the whole episode names a goal.
STYLE_LATENT = {"exact_zero_input": False, "proportional_weight": 0.0}


@dataclass
class ReproduceConfig:
    """`lerobot-latent-reproduce` configuration.

    Args:
        output_dir: Folder for datasets, models, results and figures. Must be new or empty unless
            `--overwrite=true`.
        tasks: Tasks to run (default: all four).
        models: Model types (default: all five; `pca` is required, the other metrics are relative to it).
        seeds: Independently trained models per type and task.
        num_pairs: State-action pairs recorded per task (rounded up to whole episodes).
        steps: Training steps of every neural model (the same budget for all).
        batch_size: Minibatch size of every neural model.
        hidden_dim: Hidden width of encoder and decoder, for every model.
        num_layers: Linear layers of encoder and decoder, for every model.
        kl_weight: KL weight of VAE and cVAE.
        proportional_weight: Weight of the proportionality term, for every model (the policy's default;
            0 with `exact_zero_input=false` is the paper's loss and decoder).
        zero_input_weight: Weight of the zero-input part of the proportionality term, for every model
            (the policy's default; only with `exact_zero_input=false`).
        exact_zero_input: Decode with f(z, s) − f(0, s) + a₀, for every model (the policy's default).
        reach_style: Also train every model on Reach with the style latent (`STYLE_LATENT`: the paper's
            decoder and loss, `exact_zero_input=false`, `proportional_weight=0`), on the same dataset,
            seeds and budget, and report it as `planar_reach (style latent)` beside Reach with the
            settings above. Needs `planar_reach` in `--tasks`; skipped when the settings above already
            are the style latent's.
        control_pairs: (start, goal) pairs of the controllability search per model.
        control_iterations: Adam iterations of the controllability search.
        control_lr: Adam learning rate of the controllability search.
        workers: Parallel processes (one torch thread each).
        seeds_per_job: Seeds of one (task, model) trained together as one batched ensemble in one process
            (the results per seed are the same in distribution as training them one by one; more seeds per
            job train faster, fewer balance the workers better and lose less to an interruption). The
            default, 10, trains every (task, model) as one job.
        quick: Smoke-test preset: 3 seeds, 3000 pairs, 1000 steps, 200 control pairs (flags set to
            non-default values win).
        overwrite: Delete an existing `output_dir` first.
        resume: Continue an interrupted run in `output_dir` with the same settings: keep its recorded
            datasets and the models already measured (`measured.jsonl`), run the remaining jobs.
    """

    output_dir: str = "outputs/reproduce"
    tasks: list[str] = field(default_factory=lambda: list(TASKS))
    models: list[str] = field(default_factory=lambda: list(MODELS))
    seeds: int = 10
    num_pairs: int = 10_000
    steps: int = TrainSettings.steps
    batch_size: int = TrainSettings.batch_size
    hidden_dim: int = TrainSettings.hidden_dim
    num_layers: int = TrainSettings.num_layers
    kl_weight: float = TrainSettings.kl_weight
    proportional_weight: float = TrainSettings.proportional_weight
    zero_input_weight: float = TrainSettings.zero_input_weight
    exact_zero_input: bool = TrainSettings.exact_zero_input
    reach_style: bool = True
    control_pairs: int = 1000
    control_iterations: int = 100
    control_lr: float = 0.3
    workers: int = 2
    seeds_per_job: int = 10
    quick: bool = False
    overwrite: bool = False
    resume: bool = False

    def __post_init__(self) -> None:
        if self.quick:
            defaults = ReproduceConfig()
            for name, value in QUICK.items():
                if getattr(self, name) == getattr(defaults, name):
                    setattr(self, name, value)
        unknown = [t for t in self.tasks if t not in TASKS]
        if unknown:
            raise ValueError(f"--tasks has unknown task(s) {unknown}; choose from {list(TASKS)}.")
        bad = [m for m in self.models if m not in MODELS]
        if bad:
            raise ValueError(f"--models has unknown model(s) {bad}; choose from {list(MODELS)}.")
        if "pca" not in self.models:
            raise ValueError("--models must include 'pca': accuracy and controllability are relative to it.")
        if self.resume and self.overwrite:
            raise ValueError("--resume=true keeps output_dir, --overwrite=true deletes it: pass one of them.")
        for name in (
            "seeds",
            "num_pairs",
            "steps",
            "batch_size",
            "control_pairs",
            "workers",
            "seeds_per_job",
        ):
            if getattr(self, name) < 1:
                raise ValueError(f"--{name} must be at least 1, got {getattr(self, name)}.")
        for name in ("kl_weight", "proportional_weight", "zero_input_weight"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ValueError(f"--{name} must be a finite non-negative number, got {getattr(self, name)}.")


#: Settings that do not change the results: a run may be resumed with other values.
RESUMABLE = ("workers", "overwrite", "resume")


def prepare_output_dir(cfg: ReproduceConfig) -> Path:
    """A new or emptied `output_dir`, or with `--resume`, the previous run's if its settings match."""
    output_dir = Path(cfg.output_dir)
    if cfg.resume and output_dir.exists() and any(output_dir.iterdir()):
        check_resumable(cfg, output_dir)
        return output_dir
    output_dir = fresh_output_dir(
        output_dir, cfg.overwrite, ", or --resume=true to continue an interrupted run"
    )
    (output_dir / "run.json").write_text(json.dumps({"config": dataclasses.asdict(cfg)}, indent=2))
    return output_dir


def check_resumable(cfg: ReproduceConfig, output_dir: Path) -> None:
    """Refuse to resume a run whose `run.json` is missing or whose settings differ from `cfg`."""
    run_file = output_dir / "run.json"
    if not run_file.is_file():
        raise InputMissingError(
            f"--resume=true: '{run_file}' is missing, so '{output_dir}' is not a lerobot-latent-reproduce "
            "run. Choose its output_dir, or a new folder without --resume."
        )
    saved = json.loads(run_file.read_text())["config"]
    current = dataclasses.asdict(cfg)
    differ = [name for name in current if name not in RESUMABLE and saved.get(name) != current[name]]
    if differ:
        shown = ", ".join(f"--{name}={saved.get(name)} (now {current[name]})" for name in differ)
        raise ValueError(f"--resume=true needs the interrupted run's settings: it had {shown}.")


def read_measured(log: Path) -> list[Measured]:
    """The measures an earlier (interrupted) run wrote to `measured.jsonl`."""
    if not log.is_file():
        return []
    rows = [json.loads(line) for line in log.read_text().splitlines() if line.strip()]
    return [(row["task"], row["model"], row["seed"], row["measured"]) for row in rows]


def reach_style(cfg: ReproduceConfig) -> bool:
    """Whether the run adds Reach with the style latent (`--reach_style`)."""
    already = not cfg.exact_zero_input and cfg.proportional_weight == 0
    return cfg.reach_style and "planar_reach" in cfg.tasks and not already


def make_jobs(cfg: ReproduceConfig, output_dir: Path, style: bool = False) -> list[Job]:
    """Every (task, model) in groups of `--seeds_per_job` seeds: the first group of every (task, model)
    before the second, the cheap PCA fits of a group first, so that an interrupted run has complete,
    PCA-relative results for the models it finished. `style`: instead, Reach's models with the style
    latent (`--reach_style`), their seed-0 checkpoints under `models/planar_reach_style_latent/`."""
    train = TrainSettings.of(cfg)
    tasks = cfg.tasks
    if style:
        train = dataclasses.replace(train, **STYLE_LATENT)
        tasks = ["planar_reach"]
    evaluation = EvalSettings(
        control_pairs=cfg.control_pairs, control_iterations=cfg.control_iterations, control_lr=cfg.control_lr
    )
    groups = [
        tuple(range(first, min(first + cfg.seeds_per_job, cfg.seeds)))
        for first in range(0, cfg.seeds, cfg.seeds_per_job)
    ]
    jobs = [
        Job(
            task=task,
            model=model,
            seeds=seeds,
            dataset_root=str(dataset_root(output_dir, task)),
            train=train,
            evaluation=evaluation,
            save_dir=str(output_dir / "models" / (f"{task}_style_latent" if style else task) / model)
            if 0 in seeds
            else None,
        )
        for seeds in groups
        for task in tasks
        for model in cfg.models
    ]
    return sorted(jobs, key=lambda job: (job.seeds[0], job.model != "pca"))


def is_recorded(root: Path, episodes: int) -> bool:
    """Whether `root` holds a complete recording of `episodes` episodes (e.g. from the run being resumed)."""
    try:
        check_dataset_root("local/dataset", root)
    except (OSError, ValueError):
        return False
    return json.loads((root / "meta" / "info.json").read_text()).get("total_episodes") == episodes


def reproduce(cfg: ReproduceConfig) -> dict:
    """Run the whole study and write its outputs; return the results dictionary."""
    output_dir = prepare_output_dir(cfg)
    timings = {}
    load_start = os.getloadavg()
    start = time.perf_counter()
    missing = [
        task
        for task in cfg.tasks
        if not is_recorded(dataset_root(output_dir, task), episodes_for(task, cfg.num_pairs))
    ]
    for task in missing:  # an interrupted recording is recorded again
        shutil.rmtree(dataset_root(output_dir, task), ignore_errors=True)
    record_tasks(missing, output_dir, cfg.num_pairs, cfg.workers)
    timings["record_s"] = time.perf_counter() - start

    start = time.perf_counter()
    log = output_dir / "measured.jsonl"
    earlier = read_measured(log) if cfg.resume else []
    measured = {(task, model, seed) for task, model, seed, _ in earlier}
    jobs = [
        job
        for job in make_jobs(cfg, output_dir)
        if not all((job.task, job.model, seed) in measured for seed in job.seeds)
    ]
    runs = earlier + run_jobs(jobs, cfg.workers, log)
    timings["train_evaluate_s"] = time.perf_counter() - start
    tasks = list(cfg.tasks)
    if reach_style(cfg):  # its own log: its models are Reach's, with other training settings
        start = time.perf_counter()
        style_log = output_dir / "measured_reach_style.jsonl"
        style_earlier = read_measured(style_log) if cfg.resume else []
        measured = {(model, seed) for _, model, seed, _ in style_earlier}
        jobs = [
            job
            for job in make_jobs(cfg, output_dir, style=True)
            if not all((job.model, seed) in measured for seed in job.seeds)
        ]
        style_runs = style_earlier + run_jobs(jobs, cfg.workers, style_log)
        earlier += style_earlier
        runs += [(REACH_STYLE, model, seed, values) for _, model, seed, values in style_runs]
        tasks.append(REACH_STYLE)
        timings["reach_style_s"] = time.perf_counter() - start
    results = aggregate(runs)
    results = {task: {m: results[task][m] for m in cfg.models} for task in tasks}

    start = time.perf_counter()
    make_figures(output_dir, cfg.tasks)
    timings["figures_s"] = time.perf_counter() - start
    timings["total_s"] = sum(timings.values())
    # CPU of this process and of its (finished) worker processes; the load average shows what else ran.
    usage = [resource.getrusage(who) for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
    timings["cpu_s"] = sum(u.ru_utime + u.ru_stime for u in usage)
    load = {"start": load_start, "end": os.getloadavg()}

    (output_dir / "results.json").write_text(json.dumps(results, indent=2))
    header = (
        "# Reproduction of Losey et al. (ICRA 2020), §V\n\n"
        f"`lerobot-latent-reproduce --output_dir={cfg.output_dir}"
        + (" --quick=true" if cfg.quick else "")
        + f"`: {cfg.seeds} seeds, {cfg.num_pairs} pairs per task, {cfg.steps} training steps "
        f"(batch {cfg.batch_size}) for every neural model; total {timings['total_s']:.0f} s wall, "
        f"{timings['cpu_s']:.0f} s CPU (load average {load['start'][0]:.1f} at the start)."
    )
    markdown = results_markdown({task: results[task] for task in cfg.tasks}, header)
    if REACH_STYLE in results:
        markdown += reach_style_markdown(results)
    (output_dir / "results.md").write_text(markdown)
    (output_dir / "run.json").write_text(
        json.dumps(
            {
                "config": dataclasses.asdict(cfg),
                "timings_s": timings,
                "load_average": load,
                "resumed_models": len(earlier),
            },
            indent=2,
        )
    )
    print(markdown)
    return results


#: Reach's measures compared between today's latent and the style latent in `results.md`.
REACH_COMPARED = ("reach_final_dist", "reach_path_length", "recon_rel_pca", "control_rel_pca")


def reach_style_markdown(results: dict) -> str:
    """`results.md`'s Reach with the style latent: today's settings beside it per model (the paper's value
    in parentheses), then its full table."""
    today, style = results["planar_reach"], results[REACH_STYLE]
    lines = [
        f"## {REACH_STYLE}",
        "",
        "Reach's models trained again with the paper's decoder and loss (`exact_zero_input=false`, "
        "`proportional_weight=0`: z held for the whole episode names a goal), on the same dataset, seeds "
        "and budget; each cell is the settings above → the style latent (the paper's value in parentheses).",
        "",
        "| model | " + " | ".join(METRICS[name] for name in REACH_COMPARED) + " |",
        "|---" * (len(REACH_COMPARED) + 1) + "|",
    ]
    for model in style:
        cells = []
        for name in REACH_COMPARED:
            paper = PAPER.get("planar_reach", {}).get(model, {}).get(name)
            cell = f"{today[model][name]['mean']:.3g} → {style[model][name]['mean']:.3g}"
            cells.append(cell + ("" if paper is None else f" ({paper[0]:.3g})"))
        lines.append(f"| {model} | " + " | ".join(cells) + " |")
    n = next(iter(next(iter(style.values())).values()))["n"]
    lines += ["", f"Every measure with the style latent, mean ± SD over {n} seeds:", ""]
    lines.append(results_table({"planar_reach": style}, "planar_reach"))
    return "\n\n" + "\n".join(lines) + "\n"


@parser.wrap()
def reproduce_cli(cfg: ReproduceConfig) -> dict:
    return reproduce(cfg)


def main() -> None:
    logging.basicConfig(level=logging.WARNING)
    datasets.disable_progress_bars()
    run_cli(reproduce_cli)


if __name__ == "__main__":
    main()
