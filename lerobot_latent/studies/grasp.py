"""The grasp-style study (the paper's appendix, "dexterous manipulation", Fig. 13): a 1-DoF latent action
chooses the grasp style along a learned grasp, against end-effector teleoperation.

From scratch and offline, for each object (`robosuite_grasp`: bottle, drill, spray): record the Grasp
demonstrations (20 episodes, 110 s by default, the paper's "under 2 minutes"), train a 1-DoF cVAE with the
fast trainer, make the end-effector teleoperation checkpoint, then run both conditions through LeRobot's
`eval_policy_all` with the same simulated participants. Each participant has a hidden style, the task's
goal: the episodes' intended styles are `styles` evenly spaced levels over [-1, 1] (`style_levels`: level
`seed mod styles`, so consecutive trial seeds intend every level equally often).

- `cvae`: one stick axis (left/right), nothing else; the decoder moves the arm *and* the gripper as the
  demonstrations did (the stick's gripper button is not wired to the action: the issue's operator "uses
  only left/right on the stick"). By default its latent is the paper's *style latent* (`--grasp.latent`,
  `LATENTS`): the paper's decoder and loss, so z picks how to grasp and the decoder supplies the motion
  at every z; `velocity` is the project's joystick-ready decoder (z = 0 stops). `held_stick` checks what
  the decoder does alone with the stick held constant from the start.
- `end_effector`: a person grasping with the bare gripper: the grip point between the finger pads is the
  controlled point (`tool_offset` 0), one 2-axis stick in two modes, (x, y) then (z, hand pitch: the
  rotation about the world x axis that tilts the hand from a side grasp down to a top grasp), and the
  gripper button closes and opens the fingers.

Measures per trial: `success_rate` (the task's own check, held and lifted in style, when done is
pressed), `style_error` (|achieved − intended| from the task's `info` at the trial's end),
`style_reached` (that error within the task's style tolerance, lifted or not), `completion_time_s`
(the time limit for a trial without done), and per condition the coverage of the spectrum: the Pearson
correlation between intended and achieved styles.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy import stats  # noqa: E402
from tqdm import tqdm  # noqa: E402

from lerobot_latent.checkpoints.make_interface import make_interface  # noqa: E402
from lerobot_latent.coverage import StateCoverage  # noqa: E402
from lerobot_latent.foundations.operator_contract import OperatorConfig  # noqa: E402
from lerobot_latent.policies.end_effector import EndEffectorConfig  # noqa: E402
from lerobot_latent.policies.latent_action import LatentActionConfig  # noqa: E402
from lerobot_latent.runtime.controller import LatentController  # noqa: E402
from lerobot_latent.studies.demonstrations import (  # noqa: E402
    demonstration_coverage,
    record_demonstrations,
    save_checkpoint,
)
from lerobot_latent.studies.out_of_distribution import (  # noqa: E402
    out_of_distribution,
    out_of_distribution_markdown,
)
from lerobot_latent.studies.outputs import (  # noqa: E402
    apply_quick,
    operator_label,
    require_at_least,
    write_study_outputs,
)
from lerobot_latent.studies.rollouts import Trial, run_condition, trial_json  # noqa: E402
from lerobot_latent.studies.statistics import (  # noqa: E402
    intervals_markdown,
    success_intervals,
    summarize_conditions,
    t_test,
)
from lerobot_latent.tasks.robosuite import GRASP_VARIANTS, RobosuiteGraspConfig  # noqa: E402
from lerobot_latent.training.trainer import train_latent_policy  # noqa: E402

CONDITIONS = ("cvae", "end_effector")
#: The end-effector condition's modes: (x, y), then (z, the hand's pitch about the world x axis).
GRASP_MODES = [["x", "y"], ["z", "roll"]]
#: Measure → axis label (per trial).
MEASURES = {
    "success_rate": "success rate (done)",
    "reached_rate": "reached the task's region",
    "style_error": "style error |achieved − intended|",
    "style_reached": "style reached (error ≤ tolerance)",
    "completion_time_s": "completion time (s)",
    "joystick_input": "joystick input (s)",
    "trajectory_length_m": "grip-point path (m)",
}
#: Measures tested between the conditions of each object (end effector vs cVAE; positive t: cVAE lower).
TESTED = ("success_rate", "style_error", "completion_time_s")
#: What `--quick=true` changes: one object, 4 intended styles, CI-sized recording and training.
QUICK = {
    "objects": ["drill"],
    "participants": 2,
    "trials": 2,
    "styles": 4,
    "familiarization": 0,
    "time_limit_s": 10.0,
    "demonstrations": 6,
    "train_steps": 500,
}


#: `--grasp.latent` → the cVAE's decoder settings (`LatentActionConfig` fields). `style`: the paper's
#: decoder and loss (appendix: z chooses the grasp, the robot reaches whatever the input), with no
#: deadband, since z = 0 is a style like any other; `velocity`: the policy's joystick-ready defaults.
LATENTS = {
    "style": {"exact_zero_input": False, "proportional_weight": 0.0, "deadband": 0.0},
    "velocity": {
        "exact_zero_input": LatentActionConfig.exact_zero_input,
        "proportional_weight": LatentActionConfig.proportional_weight,
        "deadband": LatentActionConfig.deadband,
    },
}


@dataclass
class GraspSettings:
    """How big the grasp-style study is (`--grasp.*`).

    Args:
        objects: The objects (`robosuite_grasp` variants), each its own cVAE and pair of conditions.
        participants: Simulated participants (each runs both conditions on every object).
        trials: Recorded trials per participant, condition and object.
        styles: Evenly spaced intended styles over [-1, 1]; participants × trials should be a multiple of
            it, so that every style is intended equally often.
        familiarization: Unrecorded trials per participant and condition before the recorded ones.
        time_limit_s: A trial without a done press ends (as a failure) after this long.
        demonstrations: Grasp demonstrations recorded per object (20 × 5.5 s = 110 s by default).
        train_steps: Training steps of each cVAE.
        latent: What the cVAE's 1-DoF latent is (`LATENTS`): `style` (the default, the paper's decoder:
            the paper's loss alone, f(z, s) decoded as is and no deadband, so z picks *how* and the
            decoder supplies the reach at every z) or `velocity` (the project's joystick-ready decoder:
            z = 0 stops and a smaller z moves slower).
        held_stick: Stick values each held constant for a whole trial, without an operator, to check
            what the cVAE does with no steering (the paper: "regardless of the user's input, the robot
            autonomously performed the high-level reaching motion"); empty for none.
        linear_speed: End-effector teleoperation's speed at full deflection, m/s.
        angular_speed: End-effector teleoperation's pitch rate at full deflection, rad/s.
        workers: Recording processes.
    """

    objects: list[str] = field(default_factory=lambda: list(GRASP_VARIANTS))
    participants: int = 4
    trials: int = 5
    styles: int = 20
    familiarization: int = 1
    time_limit_s: float = 15.0
    demonstrations: int = 20
    train_steps: int = 5000
    latent: str = "style"
    held_stick: list[float] = field(default_factory=lambda: [-1.0, -0.5, 0.0, 0.5, 1.0])
    linear_speed: float = 0.1
    angular_speed: float = 0.5
    workers: int = 2

    def __post_init__(self) -> None:
        unknown = [name for name in self.objects if name not in GRASP_VARIANTS]
        if unknown or not self.objects:
            raise ValueError(f"--grasp.objects must name some of {list(GRASP_VARIANTS)}, got {self.objects}.")
        require_at_least(
            "grasp", self, ("participants", "trials", "styles", "demonstrations", "train_steps", "workers")
        )
        if self.familiarization < 0:
            raise ValueError(f"--grasp.familiarization must be non-negative, got {self.familiarization}.")
        if self.latent not in LATENTS:
            raise ValueError(f"--grasp.latent must be one of {list(LATENTS)}, got {self.latent!r}.")
        if not all(math.isfinite(z) and -1 <= z <= 1 for z in self.held_stick):
            raise ValueError(f"--grasp.held_stick values must lie in [-1, 1], got {self.held_stick}.")
        for name in ("time_limit_s", "linear_speed", "angular_speed"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ValueError(f"--grasp.{name} must be positive, got {getattr(self, name)}.")

    def apply_quick(self) -> None:
        """`--quick=true`: the `QUICK` sizes for every field left at its default."""
        apply_quick(self, QUICK)


def grasp_env_config(
    variant: str, operator: OperatorConfig | None, axes: int, num_modes: int, settings: GraspSettings
) -> RobosuiteGraspConfig:
    """The Grasp task as both conditions meet it: the operator on, the evenly spaced intended styles, the
    trial's time limit, no rendering."""
    env_cfg = RobosuiteGraspConfig(
        task_variant=variant,
        operator=operator,
        operator_axes=axes,
        num_modes=num_modes,
        style_levels=settings.styles,
        render_mode=None,
    )
    env_cfg.episode_length = round(settings.time_limit_s * env_cfg.fps)
    return env_cfg


def cvae_config(settings: GraspSettings) -> LatentActionConfig:
    """The 1-DoF cVAE of `settings.latent` (`LATENTS`), otherwise the policy's defaults."""
    return LatentActionConfig(model="cvae", latent_dim=1, **LATENTS[settings.latent])


def held_stick(checkpoint: Path, variant: str, settings: GraspSettings, seed: int) -> list[dict]:
    """Each of `settings.held_stick` held for a whole trial from the task's start (no operator, the
    decoder alone through `LatentController`, `settings.time_limit_s`): per value the achieved style at
    the end, whether the object was ever grasped, the largest lift, and whether it was ever grasped and
    lifted by the task's `lift_height` at once (in whatever style it reached)."""
    controller = LatentController.from_pretrained(checkpoint)
    env_cfg = RobosuiteGraspConfig(task_variant=variant, render_mode=None)
    env = env_cfg.make_env()
    steps = round(settings.time_limit_s * env_cfg.fps)
    rows = []
    try:
        for z in settings.held_stick:
            observation, info = env.reset(seed=seed)
            grasped, lift, lifted = False, 0.0, False
            for _ in range(steps):
                action = controller.step(np.array([z]), observation["agent_pos"])
                observation, _, terminated, truncated, info = env.step(action)
                grasped, lift = grasped or bool(info["grasped"]), max(lift, float(info["lift"]))
                lifted = lifted or (bool(info["grasped"]) and float(info["lift"]) >= env_cfg.lift_height)
                if terminated or truncated:
                    break
            rows.append(
                {
                    "stick": float(z),
                    "achieved_style": float(info["achieved_style"]),
                    "grasped": grasped,
                    "max_lift_m": lift,
                    "lifted": lifted,
                }
            )
    finally:
        env.close()
    return rows


def train_cvae(output_dir: Path, variant: str, settings: GraspSettings, seed: int) -> tuple[Path, dict]:
    """Record the object's demonstrations and train its 1-DoF cVAE; return the checkpoint and a summary
    (training metrics and the dataset's root, whose states the cVAE was trained on)."""
    env = RobosuiteGraspConfig(task_variant=variant)
    name = f"robosuite_grasp_{variant}"
    dataset = record_demonstrations(output_dir, name, env, settings.demonstrations, seed, settings.workers)
    config = cvae_config(settings)
    result = train_latent_policy(config, dataset, steps=settings.train_steps, seed=seed)
    path = output_dir / "models" / variant / "cvae"
    save_checkpoint(result, path)
    seconds = dataset.meta.total_frames / dataset.meta.fps
    return path, {"train": result.metrics, "dataset_root": str(dataset.root), "demonstration_s": seconds}


def end_effector_interface(settings: GraspSettings) -> EndEffectorConfig:
    """End-effector teleoperation as a person grasping with the bare gripper would set it up (module
    docstring): the grip point controlled, (x, y) and (z, pitch) modes, the gripper button."""
    return EndEffectorConfig(
        modes=[list(mode) for mode in GRASP_MODES],
        tool_offset=[0.0, 0.0, 0.0],
        linear_speed=settings.linear_speed,
        angular_speed=settings.angular_speed,
    )


def prepare_grasp(
    output_dir: Path, settings: GraspSettings, operator: OperatorConfig, seed: int = 0
) -> tuple[dict[str, dict[str, Path]], dict]:
    """Train every object's cVAE and make its end-effector checkpoint; returns the checkpoints per
    object and condition, and what was trained per object."""
    checkpoints, trained = {}, {}
    for variant in tqdm(settings.objects, desc="grasp study: training", unit="object"):
        cvae_path, trained[variant] = train_cvae(output_dir, variant, settings, seed)
        trained[variant]["held_stick"] = held_stick(cvae_path, variant, settings, seed)
        interface = end_effector_interface(settings)
        ee_cfg = grasp_env_config(variant, operator, interface.axes, len(interface.modes), settings)
        ee_path = make_interface(interface, ee_cfg, output_dir / "models" / variant / "end_effector")
        checkpoints[variant] = {"cvae": cvae_path, "end_effector": ee_path}
    return checkpoints, trained


def grasp_conditions(
    checkpoints: dict[str, dict[str, Path]], settings: GraspSettings, operator: OperatorConfig, seed: int = 0
) -> tuple[dict[str, list[Trial]], dict[str, float]]:
    """Both conditions on every object with the same participants; returns the recorded trials per
    `object/condition` and each one's rollout time in seconds."""
    interface = end_effector_interface(settings)
    axes, modes = interface.axes, len(interface.modes)
    trials, seconds = {}, {}
    for variant, paths in tqdm(checkpoints.items(), desc="grasp study", unit="object"):
        setups = {
            "cvae": grasp_env_config(variant, operator, 1, 1, settings),
            "end_effector": grasp_env_config(variant, operator, axes, modes, settings),
        }
        for condition, env_cfg in setups.items():
            start = time.perf_counter()
            trials[f"{variant}/{condition}"] = run_condition(
                env_cfg,
                paths[condition],
                settings.participants,
                settings.familiarization,
                settings.trials,
                start_seed=seed,
            )
            seconds[f"{variant}/{condition}"] = time.perf_counter() - start
    return trials, seconds


def trial_values(trial: Trial, tolerance: float) -> dict[str, float]:
    """One trial's measures (`MEASURES`)."""
    error = float(trial.metrics["style_error"])
    return {
        "success_rate": float(trial.success),
        "reached_rate": float(trial.reached),
        "style_error": error,
        "style_reached": float(error <= tolerance),
        "completion_time_s": trial.completion_time_s,
        "joystick_input": trial.joystick_input,
        "trajectory_length_m": trial.trajectory_length_m,
    }


def coverage(trials: list[Trial]) -> dict:
    """How much of the spectrum a condition reaches: the correlation of achieved with intended styles (over
    all trials; `None` when the achieved styles do not vary) and the mean achieved style per level."""
    intended = np.array([trial.goal[0] for trial in trials])
    achieved = np.array([trial.metrics["achieved_style"] for trial in trials])
    r = None
    if len(trials) > 2 and np.ptp(achieved) > 0 and np.ptp(intended) > 0:
        result = stats.pearsonr(intended, achieved)
        r = {"r": float(result.statistic), "p": float(result.pvalue)}
    levels = np.unique(np.round(intended, 6))
    per_level = [float(achieved[np.isclose(intended, level)].mean()) for level in levels]
    return {
        "pearson": r,
        "n": len(trials),
        "intended": levels.tolist(),
        "achieved_mean": per_level,
        "achieved_range": [float(achieved.min()), float(achieved.max())],
    }


def results_of(trials: dict[str, list[Trial]], tolerance: float, coverages: dict[str, StateCoverage]) -> dict:
    """`results.json`: condition → measure → `{mean, std, n}`, the tests of every object's conditions,
    each condition's coverage of the style spectrum, the out-of-distribution counts (each object's
    trials against its cVAE's training states, `coverages[object]`), and the success rates, done
    pressed and reached, with 95% Wilson intervals (`rates`)."""
    values = {
        name: {m: [trial_values(t, tolerance)[m] for t in condition] for m in MEASURES}
        for name, condition in trials.items()
    }
    results = summarize_conditions(values)
    objects = sorted({name.split("/")[0] for name in trials})
    results["tests"] = [
        t_test(values, measure, f"{variant}/end_effector", f"{variant}/cvae")
        for variant in objects
        for measure in TESTED
    ]
    results["coverage"] = {name: coverage(condition) for name, condition in trials.items()}
    results["out_of_distribution"] = {}
    for variant in objects:
        conditions = {name: ts for name, ts in trials.items() if name.split("/")[0] == variant}
        results["out_of_distribution"] |= out_of_distribution(conditions, coverages[variant])
    results["out_of_distribution_threshold"] = {v: coverages[v].threshold for v in objects}
    results["rates"] = success_intervals(trials)
    return results


def results_markdown(results: dict, trials: dict[str, list[Trial]], header: str) -> str:
    """`results.md`: the measures and coverage per object and condition, then the tests."""
    shown = ("success_rate", "reached_rate", "style_error", "style_reached", "completion_time_s")
    lines = [header, "", "| object / condition | " + " | ".join(MEASURES[m] for m in shown)]
    lines[-1] += " | coverage r (intended vs achieved) | achieved range |"
    lines.append("|---" * (len(shown) + 3) + "|")
    for name in trials:
        cells = [f"{results[name][m]['mean']:.3g} ± {results[name][m]['std']:.2g}" for m in shown]
        cover = results["coverage"][name]
        r = "—" if cover["pearson"] is None else f"{cover['pearson']['r']:.2f}"
        low, high = cover["achieved_range"]
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {r} | [{low:.2f}, {high:.2f}] |")
    n = {len(ts) for ts in trials.values()}
    lines += [
        "",
        f"n = {', '.join(map(str, sorted(n)))} trials per condition. Independent t-tests, end effector vs "
        "cVAE per object (positive t: the end effector's mean is larger):",
        "",
        "| test | t | p |",
        "|---|---|---|",
    ]
    for test in results["tests"]:
        lines.append(
            f"| {test['a']} − {test['b']}: {test['measure']} | t({test['df']}) = {test['t']:.2f} | "
            f"{test['p']:.3g} |"
        )
    lines += intervals_markdown(results["rates"], "object / condition")
    for variant, threshold in results["out_of_distribution_threshold"].items():
        counts = {k: v for k, v in results["out_of_distribution"].items() if k.split("/")[0] == variant}
        lines += out_of_distribution_markdown(counts, threshold)
    return "\n".join(lines) + "\n"


def held_stick_markdown(held: dict[str, list[dict]]) -> list[str]:
    """The held-stick check per object (`held_stick`), as Markdown lines."""
    if not any(held.values()):
        return []
    lines = [
        "",
        "The cVAE with the stick held constant for a whole trial, no operator (does the decoder reach, "
        "grasp and lift by itself, and does the held value choose the style?):",
        "",
        "| object | stick | achieved style | grasped | max lift (m) | grasped and lifted |",
        "|---|---|---|---|---|---|",
    ]
    for variant, rows in held.items():
        for row in rows:
            lines.append(
                f"| {variant} | {row['stick']:+.2f} | {row['achieved_style']:+.2f} | "
                f"{'yes' if row['grasped'] else 'no'} | {row['max_lift_m']:.3f} | "
                f"{'yes' if row['lifted'] else 'no'} |"
            )
    return lines


def measures_figure(results: dict, trials: dict[str, list[Trial]], path: Path) -> Path:
    """One panel per measure: the mean per object and condition, whiskers at ± one standard error of the
    mean (an SD whisker of a success rate would leave [0, 1])."""
    shown = ("success_rate", "reached_rate", "style_error", "style_reached", "completion_time_s")
    objects = list(dict.fromkeys(name.split("/")[0] for name in trials))
    figure, axes = plt.subplots(1, len(shown), figsize=(3.6 * len(shown), 3.2))
    for ax, measure in zip(axes, shown, strict=True):
        for k, condition in enumerate(CONDITIONS):
            names = [f"{variant}/{condition}" for variant in objects]
            x = np.arange(len(objects)) + (k - 0.5) * 0.38
            means = [results[name][measure]["mean"] for name in names]
            sds = [
                results[name][measure]["std"] / np.sqrt(max(results[name][measure]["n"], 1)) for name in names
            ]
            color = "tab:orange" if condition == "cvae" else "tab:gray"
            ax.bar(x, means, width=0.36, color=color, yerr=sds, capsize=3, label=condition.replace("_", " "))
        ax.set_xticks(range(len(objects)), objects)
        ax.set_title(MEASURES[measure], fontsize=9)
    axes[0].legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path


def styles_figure(trials: dict[str, list[Trial]], tolerance: float, path: Path) -> Path:
    """Achieved against intended style, per object, both conditions (filled: success)."""
    objects = list(dict.fromkeys(name.split("/")[0] for name in trials))
    figure, axes = plt.subplots(1, len(objects), figsize=(4 * len(objects), 4), squeeze=False)
    for ax, variant in zip(axes[0], objects, strict=True):
        line = np.array([-1.0, 1.0])
        ax.fill_between(line, line - tolerance, line + tolerance, color="tab:green", alpha=0.12, lw=0)
        ax.plot(line, line, color="tab:green", lw=1, label="achieved = intended (± tolerance)")
        for condition, color, marker in (("cvae", "tab:orange", "o"), ("end_effector", "tab:gray", "s")):
            for trial in trials.get(f"{variant}/{condition}", []):
                face = color if trial.success else "none"
                ax.scatter(
                    trial.goal[0],
                    trial.metrics["achieved_style"],
                    edgecolors=color,
                    facecolors=face,
                    marker=marker,
                    s=24,
                )
            ax.scatter([], [], color=color, marker=marker, label=condition.replace("_", " "))
        ax.set_xlim(-1.1, 1.1)
        ax.set_ylim(-1.1, 1.1)
        ax.set_aspect("equal")
        ax.set_title(f"{variant} (filled: success)", fontsize=10)
        ax.set_xlabel("intended style")
    axes[0][0].set_ylabel("achieved style")
    axes[0][0].legend(fontsize=7, loc="upper left")
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path


def state_coverages(trained: dict[str, dict]) -> dict[str, StateCoverage]:
    """Per object, the coverage of its cVAE's training states (`trained[object]["dataset_root"]`)."""
    return {variant: demonstration_coverage(info["dataset_root"]) for variant, info in trained.items()}


def run_grasp_study(
    output_dir: Path,
    settings: GraspSettings,
    operator: OperatorConfig,
    seed: int,
    config: dict,
    prepared: tuple[dict[str, dict[str, Path]], dict],
    prepare_s: float = 0.0,
) -> dict:
    """Run both conditions on every object with the checkpoints of `prepare_grasp` (`prepared`, made in
    `prepare_s` seconds) and write `results.json`, `results.md`, `trials.json`, `run.json`,
    `measures.png` and `styles.png` into `output_dir`; return the results."""
    start = time.perf_counter()
    checkpoints, trained = prepared
    trials, rollout_s = grasp_conditions(checkpoints, settings, operator, seed)
    tolerance = RobosuiteGraspConfig().style_tolerance
    results = results_of(trials, tolerance, state_coverages(trained))
    results["held_stick"] = {variant: info["held_stick"] for variant, info in trained.items()}
    elapsed = prepare_s + time.perf_counter() - start
    header = (
        "# The grasp-style study in silico (Losey et al., ICRA 2020, appendix, Fig. 13)\n\n"
        f"`lerobot-latent-study --study=grasp`: objects {', '.join(settings.objects)}; "
        f"{settings.participants} simulated participants × {settings.trials} recorded trials per "
        f"condition and object after {settings.familiarization} familiarization trials, {settings.styles} "
        f"evenly spaced intended styles; {settings.demonstrations} demonstrations and "
        f"{settings.train_steps} training steps per cVAE, the {settings.latent} latent "
        f"(`--grasp.latent={settings.latent}`: {LATENTS[settings.latent]}); operator "
        f"`{operator_label(operator)}`; {elapsed:.0f} s ({prepare_s:.0f} s recording and training)."
    )
    per_trial = {name: [trial_json(t) for t in ts] for name, ts in trials.items()}
    measures_figure(results, trials, output_dir / "measures.png")
    styles_figure(trials, tolerance, output_dir / "styles.png")
    run = {"config": config, "trained": trained, "rollout_s": rollout_s, "total_s": elapsed}
    table = results_markdown(results, trials, header) + "\n".join(held_stick_markdown(results["held_stick"]))
    write_study_outputs(output_dir, results, table + "\n", per_trial, run)
    return results
