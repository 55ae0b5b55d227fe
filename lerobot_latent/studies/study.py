"""`lerobot-latent-study`: the paper's user studies in silico, by one command.

Example:
    lerobot-latent-study --study=eating --output_dir=outputs/study/eating
    lerobot-latent-study --study=eating --output_dir=outputs/study/eating_quick --quick=true
    lerobot-latent-study --study=cooking --output_dir=outputs/study/cooking
    lerobot-latent-study --study=grasp --output_dir=outputs/study/grasp

    lerobot-latent-study --study=eating --output_dir=outputs/study/eating_det \
        --operator.type=expert --operator.noise_free=true          # the deterministic expert
    lerobot-latent-study --study=eating --output_dir=outputs/study/eating_beta --betas='[3,10,30,inf]'

Simulated participants (`--operator.*`, the noisy-rational operator by default) use every condition
through LeRobot's own rollout (`eval_policy_all`). Writes `results.json` (condition → measure →
`{mean, std, n}`, `"rates"`: the success rates done pressed and reached with 95% Wilson intervals,
`"tests"`: `{measure, a, b, t, df, p}`), `results.md` (ours beside the paper's), `run.json` (settings,
training and alignment, timings), and PNG figures. `--betas` trains once and runs every condition at each
fixed β with the same participants: one such set of outputs per β in `beta_<β>/`, and `sweep.json` and
`sweep.md` (the success rates per β and condition) in `--output_dir`.
"""

import dataclasses
import json
import logging
import math
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType

import datasets
import numpy as np
import torch
from lerobot.configs import parser

from lerobot_latent.coverage import StateCoverage
from lerobot_latent.foundations.cli import fresh_output_dir, run_cli
from lerobot_latent.foundations.operator_contract import OperatorConfig, default_operator_config
from lerobot_latent.recording.episodes import DartNoise
from lerobot_latent.studies.cooking import CookingSettings, phase_rates, prepare_cooking, write_cooking
from lerobot_latent.studies.demonstrations import StudyInterrupted, demonstration_coverage
from lerobot_latent.studies.eating import GUARDED, PAPER, EatingSettings, eating_conditions, prepare_eating
from lerobot_latent.studies.figures import MEASURES, bars_figure, measure_values, trajectories_figure
from lerobot_latent.studies.grasp import GraspSettings, prepare_grasp, run_grasp_study
from lerobot_latent.studies.out_of_distribution import out_of_distribution, out_of_distribution_markdown
from lerobot_latent.studies.outputs import apply_quick, operator_label, require_at_least, write_study_outputs
from lerobot_latent.studies.rollouts import Trial, trial_json
from lerobot_latent.studies.statistics import (
    intervals_markdown,
    rate_cell,
    success_intervals,
    summarize_conditions,
    t_test,
)

STUDIES = ("eating", "cooking", "grasp")
#: What `--quick` changes: a CI-sized study.
QUICK = {"participants": 4, "trials": 2, "familiarization": 1, "demonstrations": 24, "train_steps": 2000}
#: What `--quick` changes of the HARMONIC population (`--eating.data=harmonic`): 2 × 4 levels × 3 = 24 trials.
HARMONIC_QUICK = {"participants": 2, "familiarization": 1, "trials": 3}
#: The eating study's tests: cVAE against High Assist, as in the paper (positive t: cVAE lower).
TESTED = ("completion_time_s", "joystick_input", "trajectory_length_m")


@dataclass
class StudyConfig:
    """`lerobot-latent-study` configuration.

    Args:
        study: Which study (`eating`, `cooking`, `grasp`).
        output_dir: Folder for datasets, models and results; must be new or empty unless
            `--overwrite=true`.
        operator: The simulated participants (`--operator.type=rational`, with its population ranges,
            e.g. `--operator.fixed_beta=10` for one β; `--operator.type=expert
            --operator.noise_free=true` for the deterministic expert).
        betas: A β sweep: train once, then run every condition at each of these fixed β (`inf`: greedy
            choice) with the same participants (`--operator.fixed_beta`, their other parameters as
            drawn); outputs per β in `beta_<β>/`, the rates of all in `sweep.md`. Empty: one run.
        eating: Size of the eating study (participants, trials, familiarization, demonstrations, ...) and
            the data of its cVAE (`--eating.data=scripted|harmonic`, `--eating.harmonic.*`).
        cooking: Size of the cooking study (participants, demonstrations, time limits, ...).
        grasp: Size of the grasp-style study (`lerobot_latent.studies.grasp.GraspSettings`).
        quick: A CI-sized run (fewer participants, trials, demonstrations and training steps).
        seed: Seed of the demonstrations, the training and the first participant.
        overwrite: Delete an existing `output_dir` first.
        resume: Continue an interrupted study (Ctrl-C, SIGTERM, a crash) in its `output_dir`, with the same
            flags as the first run: its recorded demonstrations are reused (an interrupted recording is
            continued with the seeds an uninterrupted one would draw), and in the eating study also its
            trained cVAE and finished conditions (`conditions/<name>.json`). The results equal an
            uninterrupted run's.
    """

    study: str = "eating"
    output_dir: str = "outputs/study"
    operator: OperatorConfig = field(default_factory=default_operator_config)
    betas: list[float] = field(default_factory=list)
    eating: EatingSettings = field(default_factory=EatingSettings)
    cooking: CookingSettings = field(default_factory=CookingSettings)
    grasp: GraspSettings = field(default_factory=GraspSettings)
    quick: bool = False
    seed: int = 0
    overwrite: bool = False
    resume: bool = False

    def __post_init__(self) -> None:
        if self.resume and self.overwrite:
            raise ValueError("--resume=true continues output_dir and --overwrite=true deletes it: pass one.")
        if self.study not in STUDIES:
            raise ValueError(f"--study must be one of {list(STUDIES)}, got {self.study!r}.")
        if self.operator.type == "none":
            raise ValueError("A study needs simulated participants: --operator.type=rational (or expert).")
        if self.betas:
            if not hasattr(self.operator, "fixed_beta"):
                raise ValueError(
                    f"--betas needs an operator with a β (--operator.type=rational or expert), got "
                    f"{self.operator.type!r}."
                )
            if getattr(self.operator, "noise_free", False) or self.operator.fixed_beta is not None:
                raise ValueError(
                    "--betas sets each run's β: drop --operator.noise_free and --operator.fixed_beta."
                )
            if len(set(self.betas)) != len(self.betas) or not all(b >= 0 for b in self.betas):
                raise ValueError(f"--betas must be distinct values >= 0 (inf: greedy), got {self.betas}.")
        if self.study == "cooking":
            if self.quick:
                self.cooking.apply_quick()
            self.cooking.validate()
        if self.quick:
            self.grasp.apply_quick()
            apply_quick(self.eating, QUICK)
            apply_quick(self.eating.harmonic, HARMONIC_QUICK)
        require_at_least("eating", self.eating, ("participants", "trials", "demonstrations", "train_steps"))
        if self.eating.familiarization < 0:
            raise ValueError("--eating.familiarization must be non-negative.")
        if not self.eating.time_limit_s > 0:
            raise ValueError(f"--eating.time_limit_s must be positive, got {self.eating.time_limit_s}.")
        self.eating.validate_data(self.seed)
        try:  # a bad --eating.relabel_*, start_noise or dart_noise is refused before anything is recorded
            self.eating.cvae_config()
            self.eating.demonstrations_env()
            DartNoise.check_sigma(self.eating.dart_noise)
        except ValueError as error:
            message = str(error)
            for prefix in ("--policy.", "--env.", "--dataset."):
                message = message.replace(prefix, "--eating.")
            raise ValueError(message) from None


def results_of(trials: dict[str, list[Trial]], coverage: StateCoverage) -> dict:
    """`results.json`: per-condition summaries, the success rates (done pressed and reached, with 95%
    Wilson intervals), the paper's t-tests and the out-of-distribution counts."""
    values = {
        name: {measure: measure_values(condition, measure).tolist() for measure in MEASURES}
        for name, condition in trials.items()
    }
    results = summarize_conditions(values)
    results["rates"] = success_intervals(trials)
    results["tests"] = [t_test(values, measure, "high_assist", "cvae") for measure in TESTED]
    results["out_of_distribution"] = out_of_distribution(trials, coverage)
    results["out_of_distribution_threshold"] = coverage.threshold
    if GUARDED in trials:
        results["guard"] = {GUARDED: guard_summary(trials[GUARDED])}
    return results


def guard_summary(trials: list[Trial]) -> dict:
    """The guarded condition's hand-overs: the mean share of steps with the fallback in control, the mean
    and largest number of hand-overs per trial, and the trials that were ever handed over."""
    hand_overs = [trial.hand_overs for trial in trials]
    return {
        "fallback_share_mean": float(np.mean([trial.fallback_share for trial in trials])),
        "hand_overs_mean": float(np.mean(hand_overs)),
        "hand_overs_max": int(max(hand_overs)),
        "trials_handed_over": int(sum(trial.fallback_share > 0 for trial in trials)),
        "trials": len(trials),
    }


def results_markdown(results: dict, trials: dict[str, list[Trial]], header: str) -> str:
    """`results.md`: the measures per condition, the success rates with their intervals, and the tests
    beside the paper's."""
    lines = [header, "", "| condition | " + " | ".join(MEASURES.values()) + " |"]
    lines.append("|---" * (len(MEASURES) + 1) + "|")
    for name in trials:
        cells = [f"{results[name][m]['mean']:.3g} ± {results[name][m]['std']:.2g}" for m in MEASURES]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    n = len(trials["cvae"])
    successes = sum(trial.success for trial in trials["cvae"])
    paper_k, paper_n = PAPER["cvae_successes"]
    lines += [
        "",
        f"n = {n} trials per condition. cVAE successes: {successes}/{n} (paper: {paper_k}/{paper_n}).",
        *intervals_markdown(results["rates"]),
        "",
        "Independent t-tests, High Assist vs cVAE (positive t: cVAE lower), beside the paper's t(158):",
        "",
        "| measure | ours | paper |",
        "|---|---|---|",
    ]
    for test in results["tests"]:
        paper_t, paper_p = PAPER["tests"][test["measure"]]
        lines.append(
            f"| {test['measure']} | t({test['df']}) = {test['t']:.2f}, p = {test['p']:.3g} | "
            f"t(158) = {paper_t}, {paper_p} |"
        )
    lines += out_of_distribution_markdown(
        results["out_of_distribution"], results["out_of_distribution_threshold"]
    )
    if "guard" in results:
        guard = results["guard"][GUARDED]
        lines += [
            "",
            f"{GUARDED} (the cVAE with `--policy.guard=end_effector`, docs/guard.md): the fallback in "
            f"control on {100 * guard['fallback_share_mean']:.1f}% of the steps (mean over trials); "
            f"{guard['trials_handed_over']}/{guard['trials']} trials ever under the fallback; hand-overs per "
            f"trial {guard['hand_overs_mean']:.2f} on average, at most {guard['hand_overs_max']}.",
        ]
    return "\n".join(lines) + "\n"


def write_eating(
    output_dir: Path, cfg: StudyConfig, operator: OperatorConfig, prepared: tuple, prepare_s: float
) -> dict:
    """Run every eating condition with the checkpoints of `prepare_eating` and write the outputs."""
    start = time.perf_counter()
    checkpoints, trained = prepared
    trials = eating_conditions(checkpoints, cfg.eating, operator, cfg.seed, output_dir)
    results = results_of(trials, demonstration_coverage(trained["dataset_root"]))
    elapsed = prepare_s + time.perf_counter() - start
    header = (
        "# The eating study in silico (Losey et al., ICRA 2020, §VI-A)\n\n"
        f"`lerobot-latent-study --study=eating{' --quick=true' if cfg.quick else ''}`: "
        f"{cfg.eating.participants} simulated participants × {cfg.eating.trials} recorded trials per "
        f"condition after {cfg.eating.familiarization} familiarization trials; operator "
        f"`{operator_label(operator)}`; cVAE data `{cfg.eating.data}`; {elapsed:.0f} s ({prepare_s:.0f} s "
        "recording and training)."
    )
    per_trial = {name: [trial_json(t) for t in ts] for name, ts in trials.items()}
    bars_figure(trials, output_dir / "measures.png")
    trajectories_figure(trials, ("high_assist", "cvae"), output_dir / "trajectories.png")
    run = {
        "config": dataclasses.asdict(cfg),
        "operator": dataclasses.asdict(operator) | {"type": operator.type},
        "trained": trained,
        "total_s": elapsed,
    }
    write_study_outputs(output_dir, results, results_markdown(results, trials, header), per_trial, run)
    return results


def _prepare(cfg: StudyConfig, output_dir: Path) -> tuple:
    """Record, train and make every condition's checkpoint (what all runs of a β sweep share)."""
    if cfg.study == "cooking":
        return prepare_cooking(output_dir, cfg.cooking, cfg.operator, cfg.seed)
    if cfg.study == "grasp":
        return prepare_grasp(output_dir, cfg.grasp, cfg.operator, cfg.seed)
    return prepare_eating(output_dir, cfg.eating, cfg.operator, cfg.seed)


def _conditions(
    cfg: StudyConfig, output_dir: Path, operator: OperatorConfig, prepared: tuple, prepare_s: float
) -> dict:
    """Run every condition with `operator` and write one set of outputs into `output_dir`."""
    if cfg.study == "cooking":
        return write_cooking(output_dir, cfg.cooking, operator, cfg.seed, cfg.quick, prepared, prepare_s)
    if cfg.study == "grasp":
        config = dataclasses.asdict(cfg)
        return run_grasp_study(output_dir, cfg.grasp, operator, cfg.seed, config, prepared, prepare_s)
    return write_eating(output_dir, cfg, operator, prepared, prepare_s)


def beta_folder(beta: float) -> str:
    """The folder of one β of a sweep: `beta_<β>` (`beta_inf` for greedy choice)."""
    return "beta_inf" if math.isinf(beta) else f"beta_{beta:g}"


def sweep_markdown(sweep: dict[str, dict], cfg: StudyConfig) -> str:
    """`sweep.md`: per β and condition (cooking: and phase), done pressed and reached, with 95% Wilson
    intervals."""
    lines = [
        f"# β sweep of the {cfg.study} study",
        "",
        f"`lerobot-latent-study --study={cfg.study}{' --quick=true' if cfg.quick else ''} "
        f"--betas={list(cfg.betas)}` with operator `{cfg.operator.type}`: the same participants (their "
        "reaction time, noise, memory and done threshold as drawn) at each fixed β, with the same "
        "checkpoints. k/n = rate [95% Wilson interval].",
        "",
        "| β | condition | done pressed | reached the task's region |",
        "|---|---|---|---|",
    ]
    for beta, rates in sweep.items():
        for name, rate in rates.items():
            lines.append(f"| {beta} | {name} | {rate_cell(rate['done'])} | {rate_cell(rate['reached'])} |")
    return "\n".join(lines) + "\n"


def run_study(cfg: StudyConfig) -> dict:
    """Run the study and write its outputs; return the results (of a sweep: β → results)."""
    if cfg.resume:
        output_dir = Path(cfg.output_dir)
        output_dir.mkdir(parents=True, exist_ok=True)
    else:
        output_dir = fresh_output_dir(cfg.output_dir, cfg.overwrite, " or --resume=true to continue it")
    start = time.perf_counter()
    prepared = _prepare(cfg, output_dir)
    prepare_s = time.perf_counter() - start
    if not cfg.betas:
        return _conditions(cfg, output_dir, cfg.operator, prepared, prepare_s)
    results, sweep = {}, {}
    for beta in cfg.betas:
        folder = output_dir / beta_folder(beta)
        folder.mkdir(exist_ok=cfg.resume)
        operator = dataclasses.replace(cfg.operator, fixed_beta=float(beta))
        results[f"{beta:g}"] = _conditions(cfg, folder, operator, prepared, prepare_s)
        rates = results[f"{beta:g}"]["rates"]
        sweep[f"{beta:g}"] = phase_rates(rates) if cfg.study == "cooking" else rates
    (output_dir / "sweep.json").write_text(json.dumps(sweep, indent=2))
    markdown = sweep_markdown(sweep, cfg)
    (output_dir / "sweep.md").write_text(markdown)
    print(markdown)
    return results


@parser.wrap()
def study_cli(cfg: StudyConfig) -> dict:
    return run_study(cfg)


def _interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt


def main() -> None:
    logging.basicConfig(level=logging.WARNING)
    datasets.disable_progress_bars()
    torch.set_num_threads(1)
    signal.signal(signal.SIGTERM, _interrupt)  # stops like Ctrl-C (the recorder handles both itself)
    try:
        run_cli(study_cli)
    except (KeyboardInterrupt, StudyInterrupted) as stop:
        during = f" while {stop}" if isinstance(stop, StudyInterrupted) else ""
        print(
            f"\n{Path(sys.argv[0]).name}: interrupted{during}; what finished is kept. Rerun the same command "
            "with --resume=true to continue.",
            file=sys.stderr,
        )
        raise SystemExit(130) from None


if __name__ == "__main__":
    main()
