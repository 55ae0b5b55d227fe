"""The cooking study (paper §VI-B, "apple pie"): learned latent actions against end-effector teleoperation.

From scratch and offline: record the Cook demonstrations (the whole recipe, under 7 minutes), train a
2-DoF cVAE with the fast trainer (the gripper button drives its gripper entry), align it with the stick,
make the end-effector interface (two 2-axis sticks, a linear/angular toggle and the gripper button:
`COOKING_MODES`), then run both conditions through LeRobot's `eval_policy_all` with the same simulated
participants. Within a condition every participant does the three sub-tasks separately (robot at home
each), then the whole recipe with the bowl and bin re-arranged; their operator (what they have learned of
the interface) carries over from task to task. The measures are taken on the recipe (plus the sub-tasks'
success rates); the paired t-tests compare the conditions per participant, as the paper's t(10).

Counterbalancing: the paper alternated which condition came first. Here each condition meets fresh
copies of the same participants (same seeds, so the same parameters and goals), so nothing carries over
between conditions and the order of conditions cannot matter; the order that does matter, within a
condition (eggs, flour, apple, then the recipe), is the paper's, for both conditions.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lerobot.utils.constants import OBS_STATE
from tqdm import tqdm

from lerobot_latent.checkpoints.make_interface import make_interface
from lerobot_latent.coverage import StateCoverage
from lerobot_latent.foundations.operator_contract import Operator, OperatorConfig
from lerobot_latent.policies.end_effector.configuration_end_effector import COOKING_MODES, EndEffectorConfig
from lerobot_latent.policies.latent_action import LatentActionConfig
from lerobot_latent.runtime.decoder import LatentDecoder
from lerobot_latent.studies.cooking_progress import cooking_progress, progress_markdown
from lerobot_latent.studies.demonstrations import (
    demonstration_coverage,
    record_demonstrations,
    save_checkpoint,
)
from lerobot_latent.studies.figures import MEASURES, bars_figure, measure_values, trajectories_figure
from lerobot_latent.studies.out_of_distribution import out_of_distribution, out_of_distribution_markdown
from lerobot_latent.studies.outputs import apply_quick, operator_label, require_at_least, write_study_outputs
from lerobot_latent.studies.rollouts import Trial, run_condition, trial_json
from lerobot_latent.studies.statistics import (
    intervals_markdown,
    success_intervals,
    summarize_conditions,
    t_test,
)
from lerobot_latent.tasks.robosuite import RobosuiteCookConfig
from lerobot_latent.training.data import load_columns
from lerobot_latent.training.stick_alignment import ALIGNMENT_TASKS, align
from lerobot_latent.training.trainer import train_latent_policy

CONDITIONS = ("cvae", "end_effector")
#: What each participant does per condition, in order: the sub-tasks separately, then the recipe.
SUBTASKS = ("eggs", "flour", "apple")
PHASES = (*SUBTASKS, "recipe")
#: The action entry of the gripper button in the robosuite tasks (7 arm joint velocities, then it).
GRIPPER_ACTION_INDEX = 7
#: The paper's paired t-tests on the whole recipe, cVAE vs End-Effector, t(10) (negative: cVAE lower).
PAPER = {"completion_time_s": (-6.9, "p < .001"), "joystick_input": (-5.1, "p < .001")}
TESTED = ("completion_time_s", "joystick_input", "trajectory_length_m")
#: What `--quick` changes: a CI-sized study (two participants, two recorded demonstrations, short trials).
QUICK = {
    "participants": 2,
    "demonstrations": 2,
    "train_steps": 1000,
    "subtask_time_s": 10.0,
    "recipe_time_s": 15.0,
}


@dataclass
class CookingSettings:
    """How big the cooking study is (`--cooking.*`).

    Args:
        participants: Simulated participants (each runs both conditions; the paper had 11).
        demonstrations: Cook recipe demonstrations recorded for the cVAE (7 are 406 s, the paper < 7 min).
        train_steps: Training steps of the cVAE.
        latent_dim: Latent (stick) dimensions of the cVAE (the paper's 2).
        subtask_time_s: A sub-task trial without a done press ends (as a failure) after this long.
        recipe_time_s: The same for the whole recipe.
        workers: Recording processes.
    """

    participants: int = 11
    demonstrations: int = 7
    train_steps: int = 15_000
    latent_dim: int = 2
    subtask_time_s: float = 60.0
    recipe_time_s: float = 180.0
    workers: int = 2

    def apply_quick(self) -> None:
        """`--quick=true`: the `QUICK` sizes for every field left at its default."""
        apply_quick(self, QUICK)

    def validate(self) -> None:
        require_at_least(
            "cooking", self, ("participants", "demonstrations", "train_steps", "latent_dim", "workers")
        )
        if self.participants < 2:
            raise ValueError("--cooking.participants must be at least 2 (the paired t-tests need two).")
        for name in ("subtask_time_s", "recipe_time_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"--cooking.{name} must be positive, got {getattr(self, name)}.")


def cook_env_config(
    operator: OperatorConfig, num_modes: int, axes: int, phase: str, time_limit_s: float
) -> RobosuiteCookConfig:
    """Cook as a condition evaluates one phase: a sub-task (the usual layout) or the recipe (bowl and
    bin re-arranged), the operator on, the trial's time limit, no rendering."""
    return RobosuiteCookConfig(
        subtask=phase,
        rearrange=phase == "recipe",
        episode_length=round(time_limit_s * 20),
        operator=operator,
        operator_axes=axes,
        num_modes=num_modes,
        render_mode=None,
    )


def train_aligned_cvae(output_dir: Path, settings: CookingSettings, seed: int) -> tuple[Path, dict, dict]:
    """Record Cook, train the cVAE (the gripper button on its gripper entry), align it with the stick;
    return its checkpoint, what was trained, and the end-effector interface's controlled point."""
    dataset = record_demonstrations(
        output_dir, "robosuite_cook", RobosuiteCookConfig(), settings.demonstrations, seed, settings.workers
    )
    config = LatentActionConfig(
        model="cvae", latent_dim=settings.latent_dim, gripper_action_index=GRIPPER_ACTION_INDEX
    )
    result = train_latent_policy(config, dataset, steps=settings.train_steps, seed=seed)
    from lerobot_latent.tasks.robosuite.views import cook_pour_point_offset  # (imports robosuite)

    env = RobosuiteCookConfig().make_env().unwrapped
    env.reset(seed=seed)
    task = env.task_env
    # The end-effector interface controls the pour point (the lip of a container held by its handle),
    # the point the person watches (`CookView`); in the grip site's frame.
    tool_offset = task.site_pose(task.grip_site)[1].T @ cook_pour_point_offset(task)
    decoder = LatentDecoder(result.policy, result.preprocessor, result.postprocessor, env.max_joint_velocity)
    states = load_columns(dataset, [OBS_STATE])[OBS_STATE]
    picks = np.linspace(0, len(states) - 1, min(500, len(states))).round().astype(int)
    alignment = align(decoder, env, states[picks].double().numpy(), ALIGNMENT_TASKS["robosuite_cook"], 1 / 20)
    env.close()
    path = output_dir / "models" / "cvae"
    save_checkpoint(result, path)
    trained = {
        "train": result.metrics,
        "alignment": alignment,
        "dataset_root": str(dataset.root),
        "demonstration_s": dataset.meta.total_frames / dataset.meta.fps,
    }
    return path, trained, {"tool_offset": tool_offset.tolist()}


def prepare_cooking(
    output_dir: Path, settings: CookingSettings, operator: OperatorConfig, seed: int = 0
) -> tuple[dict[str, tuple[Path, int, int]], dict]:
    """Train the cVAE and make the End-Effector checkpoint; returns each condition's checkpoint, number
    of modes and stick axes, and what was trained (including the cVAE's training states, for an
    out-of-distribution measure, and the end-effector interface's controlled point)."""
    cvae_path, trained, interface = train_aligned_cvae(output_dir, settings, seed)
    policy = EndEffectorConfig(
        modes=[list(mode) for mode in COOKING_MODES], tool_offset=interface["tool_offset"]
    )
    env_cfg = cook_env_config(operator, len(policy.modes), policy.axes, "recipe", settings.recipe_time_s)
    checkpoints = {
        "cvae": (cvae_path, 1, settings.latent_dim),
        "end_effector": (make_interface(policy, env_cfg, output_dir / "models" / "end_effector"), 2, 4),
    }
    trained["end_effector"] = interface
    return checkpoints, trained


def cooking_conditions(
    checkpoints: dict[str, tuple[Path, int, int]],
    settings: CookingSettings,
    operator: OperatorConfig,
    seed: int = 0,
) -> dict[str, dict[str, list[Trial]]]:
    """Both conditions with the same participants; returns the trials per condition and phase (sub-task
    or recipe)."""
    trials: dict[str, dict[str, list[Trial]]] = {}
    for condition in tqdm(CONDITIONS, desc="cooking study", unit="condition"):
        path, num_modes, axes = checkpoints[condition]
        operators: dict[int, Operator] = {}  # each participant's, carried from task to task
        trials[condition] = {}
        for phase in PHASES:
            limit = settings.recipe_time_s if phase == "recipe" else settings.subtask_time_s
            env_cfg = cook_env_config(operator, num_modes, axes, phase, limit)
            trials[condition][phase] = run_condition(
                env_cfg, path, settings.participants, 0, 1, start_seed=seed, operators=operators
            )
    return trials


def results_of(trials: dict[str, dict[str, list[Trial]]], coverage: StateCoverage) -> dict:
    """`results.json`: per condition the recipe's measures and each sub-task's success rate; the paired
    t-tests cVAE vs End-Effector on the recipe (negative t: cVAE lower, the paper's sign); the
    out-of-distribution counts over every trial (sub-tasks and recipe) of each condition; how far the
    trials of each phase got (`progress`: trials that reached each sub-goal); per condition and phase the
    success rates, done pressed and reached, with 95% Wilson intervals (`rates`)."""
    values = {}
    for name, phases in trials.items():
        values[name] = {m: measure_values(phases["recipe"], m).tolist() for m in MEASURES}
        for subtask in SUBTASKS:
            values[name][f"{subtask}_success_rate"] = measure_values(phases[subtask], "success_rate").tolist()
    results = summarize_conditions(values)
    results["tests"] = [t_test(values, m, "cvae", "end_effector", paired=True) for m in TESTED]
    every_trial = {name: [t for phase in PHASES for t in phases[phase]] for name, phases in trials.items()}
    results["out_of_distribution"] = out_of_distribution(every_trial, coverage)
    results["out_of_distribution_threshold"] = coverage.threshold
    results["progress"] = cooking_progress(trials)
    results["rates"] = {name: success_intervals(phases) for name, phases in trials.items()}
    return results


def phase_rates(rates: dict[str, dict[str, dict]]) -> dict[str, dict]:
    """`results["rates"]` (condition → phase → rates) keyed `"condition / phase"`."""
    return {f"{name} / {phase}": rate for name, phases in rates.items() for phase, rate in phases.items()}


def results_markdown(results: dict, header: str) -> str:
    """`results.md`: the measures per condition, and the tests beside the paper's."""
    columns = [*MEASURES, *(f"{s}_success_rate" for s in SUBTASKS)]
    labels = [f"recipe {label}" for label in MEASURES.values()] + [f"{s} success" for s in SUBTASKS]
    lines = [header, "", "| condition | " + " | ".join(labels) + " |", "|---" * (len(columns) + 1) + "|"]
    for name in CONDITIONS:
        cells = [f"{results[name][m]['mean']:.3g} ± {results[name][m]['std']:.2g}" for m in columns]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    n = results["cvae"]["completion_time_s"]["n"]
    lines += [
        "",
        f"n = {n} participants per condition (one recipe and one trial of each sub-task each; mean ± SD).",
        "A trial that times out counts its whole time limit. Paired t-tests, cVAE vs End-Effector on the "
        "recipe (negative t: cVAE lower), beside the paper's t(10):",
        "",
        "| measure | ours | paper |",
        "|---|---|---|",
    ]
    for test in results["tests"]:
        paper_t, paper_p = PAPER.get(test["measure"], ("—", ""))
        paper = f"t(10) = {paper_t}, {paper_p}" if paper_p else "not reported"
        lines.append(
            f"| {test['measure']} | t({test['df']}) = {test['t']:.2f}, p = {test['p']:.3g} | {paper} |"
        )
    lines += out_of_distribution_markdown(
        results["out_of_distribution"], results["out_of_distribution_threshold"]
    )
    lines += intervals_markdown(phase_rates(results["rates"]), "condition / phase")
    lines += progress_markdown(results["progress"])
    return "\n".join(lines) + "\n"


def write_cooking(
    output_dir: Path,
    settings: CookingSettings,
    operator: OperatorConfig,
    seed: int,
    quick: bool,
    prepared: tuple[dict[str, tuple[Path, int, int]], dict],
    prepare_s: float = 0.0,
) -> dict:
    """Run both conditions with the checkpoints of `prepare_cooking` (`prepared`, made in `prepare_s`
    seconds) and write `results.json`, `results.md`, `trials.json`, `run.json` and the figures
    (`measures.png`: the recipe's measures, as the paper's Fig. 12; `trajectories.png`: the recipes'
    pour-point paths seen from above, as Fig. 11) into `output_dir`; return the results."""
    start = time.perf_counter()
    checkpoints, trained = prepared
    trials = cooking_conditions(checkpoints, settings, operator, seed)
    results = results_of(trials, demonstration_coverage(trained["dataset_root"]))
    elapsed = prepare_s + time.perf_counter() - start
    header = (
        "# The cooking study in silico (Losey et al., ICRA 2020, §VI-B)\n\n"
        f"`lerobot-latent-study --study=cooking{' --quick=true' if quick else ''}`: "
        f"{settings.participants} simulated participants; per condition the three sub-tasks "
        f"({settings.subtask_time_s:.0f} s limit each), then the re-arranged recipe "
        f"({settings.recipe_time_s:.0f} s limit); cVAE trained on {trained['demonstration_s']:.0f} s of "
        f"demonstrations for {settings.train_steps} steps; operator `{operator_label(operator)}`; "
        f"{elapsed:.0f} s ({prepare_s:.0f} s recording and training)."
    )
    per_trial = {
        name: {phase: [trial_json(t) for t in ts] for phase, ts in phases.items()}
        for name, phases in trials.items()
    }
    recipes = {name: phases["recipe"] for name, phases in trials.items()}
    bars_figure(recipes, output_dir / "measures.png")
    trajectories_figure(recipes, CONDITIONS, output_dir / "trajectories.png")
    run = {
        "settings": dataclasses.asdict(settings),
        "operator": dataclasses.asdict(operator) | {"type": operator.type},
        "trained": trained,
        "total_s": elapsed,
    }
    write_study_outputs(output_dir, results, results_markdown(results, header), per_trial, run)
    return results
