"""The eating study (paper §VI-A, HARMONIC-style): learned latent actions against shared autonomy.

From scratch and offline: make the four shared-autonomy checkpoints (No, Low, High and Full Assist),
record the Feed demonstrations (`--eating.data`: the scripted demonstrator's, or the HARMONIC-style trials
of a separate population using those four levels, `studies.harmonic`), train a 2-DoF cVAE with the fast
trainer, align it with the stick, then run every condition through LeRobot's `eval_policy_all` with the
same simulated participants (the expert control, `--operator.type=expert`, is given each condition's
checkpoint for its oracle). `--eating.guarded=true` adds `cvae_guarded`, the same cVAE with the guard
(docs/guard.md).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import OBS_STATE
from tqdm import tqdm

from lerobot_latent.checkpoints.make_interface import make_interface
from lerobot_latent.foundations.operator_contract import OperatorConfig, default_operator_config
from lerobot_latent.policies.end_effector.configuration_end_effector import EndEffectorConfig
from lerobot_latent.policies.latent_action import LatentActionConfig
from lerobot_latent.policies.shared_autonomy import SharedAutonomyConfig
from lerobot_latent.runtime.decoder import LatentDecoder
from lerobot_latent.studies.demonstrations import record_demonstrations, save_checkpoint, saved_training
from lerobot_latent.studies.harmonic import HARMONIC_NAME, HarmonicSettings, record_harmonic
from lerobot_latent.studies.rollouts import Trial, read_trials, run_condition, write_trials
from lerobot_latent.tasks.robosuite import RobosuiteFeedConfig
from lerobot_latent.training.data import load_columns
from lerobot_latent.training.stick_alignment import ALIGNMENT_TASKS, align
from lerobot_latent.training.trainer import train_latent_policy

#: The study's conditions: ours, then the four HARMONIC shared-autonomy levels.
ASSIST_LEVELS = ("no_assist", "low_assist", "high_assist", "full_assist")
CONDITIONS = ("cvae", *ASSIST_LEVELS)
#: The opt-in condition (`--eating.guarded=true`): the same cVAE trained with the guard (docs/guard.md).
GUARDED = "cvae_guarded"
#: Its guard's fallback: the stick drives the `end_effector` policy's Panda teleoperation in HARMONIC's
#: three modes (the shared-autonomy levels' modes), so the participant always has a way back.
GUARDED_FALLBACK = "end_effector"
#: What the cVAE can be trained on (`--eating.data`).
DATA = ("scripted", "harmonic")
#: The paper's numbers (§VI-A): cVAE successes, and the t-tests of cVAE against High Assist, t(158).
PAPER = {
    "cvae_successes": (44, 50),
    "tests": {
        "completion_time_s": (2.95, "p < .05"),
        "joystick_input": (2.49, "p < .05"),
        "trajectory_length_m": (9.39, "p < .001"),
    },
}


@dataclass
class EatingSettings:
    """How big the eating study is.

    Args:
        participants: Simulated participants (each runs every condition).
        trials: Recorded trials per participant and condition (each with a morsel chosen by the seed).
        familiarization: Unrecorded trials per participant and condition before the recorded ones.
        time_limit_s: A trial without a done press ends (as a failure) after this long.
        data: What the cVAE is trained on: `scripted` (the Feed demonstrator's `demonstrations` episodes
            from the home pose) or `harmonic` (the kept trials of a separate simulated population using
            the four shared-autonomy levels, the paper's own protocol: `harmonic`, `studies.harmonic`).
        demonstrations: Feed demonstrations recorded for the cVAE (`data=scripted`).
        harmonic: The HARMONIC population (`data=harmonic`): its first seed, size and trials per level.
        train_steps: Training steps of the cVAE.
        latent_dim: Latent (stick) dimensions of the cVAE.
        relabel_copies: Noisy-state relabeling of the cVAE's training (`LatentActionConfig.relabel_*`, as
            the paper's authors trained): noisy copies per demonstrated state; 0 trains on the
            demonstrations as recorded. The default (5 copies, σ 0.05 rad, look-ahead 5) was chosen on a
            validation population (`scripts/eating_recipe.py --seed=1000`, docs/studies.md).
        relabel_sigma: The relabeling's state noise, rad.
        relabel_horizon: The relabeling's look-ahead, steps.
        start_noise: Demonstrations with coverage: each Feed demonstration starts from the home pose
            perturbed by Gaussian noise of this standard deviation on every joint (`--env.start_noise`),
            rad; 0 starts every one at the home pose.
        dart_noise: Demonstrations with coverage: DART-style noise on the executed joint velocities,
            which the scripted demonstrator then corrects (the recorded action is its correction;
            `--dataset.dart_noise`), rad/s; 0 records clean paths. Both defaults (0.05 rad, 0.03 rad/s)
            and the relabeling together were the best recipe on the validation population for the
            population expert and the learning operator alike (docs/studies.md, the causal table).
        workers: Recording processes.
        guarded: Also run `cvae_guarded`: the same cVAE (same data, recipe and seed) trained with
            `--policy.guard=end_effector` (docs/guard.md), with the same participants; its trials report
            `fallback_share` and `hand_overs`. Off by default (the study's default outputs unchanged).
    """

    participants: int = 10
    trials: int = 5
    familiarization: int = 3
    time_limit_s: float = 15.0
    data: str = "scripted"
    demonstrations: int = 80
    harmonic: HarmonicSettings = field(default_factory=HarmonicSettings)
    train_steps: int = 15_000
    latent_dim: int = 2
    relabel_copies: int = 5
    relabel_sigma: float = 0.05
    relabel_horizon: int = 5
    start_noise: float = 0.05
    dart_noise: float = 0.03
    workers: int = 2
    guarded: bool = False

    def conditions(self) -> tuple[str, ...]:
        """The conditions this study runs, in order (`cvae_guarded` last, with `guarded`)."""
        return (*CONDITIONS, GUARDED) if self.guarded else CONDITIONS

    def demonstrations_env(self) -> RobosuiteFeedConfig:
        """The Feed task the demonstrations are recorded in (its perturbed starts)."""
        return RobosuiteFeedConfig(start_noise=self.start_noise)

    def cvae_config(self, guard: str = "off") -> LatentActionConfig:
        """The study's cVAE, with its training recipe (`guard`: `--policy.guard`, the `cvae_guarded`
        condition's `end_effector`)."""
        relabel = {}
        if self.relabel_copies:
            relabel = {
                "relabel_copies": self.relabel_copies,
                "relabel_sigma": self.relabel_sigma,
                "relabel_horizon": self.relabel_horizon,
                "relabel_task": "robosuite_feed",
            }
        return LatentActionConfig(model="cvae", latent_dim=self.latent_dim, guard=guard, **relabel)

    def participant_seeds(self, seed: int) -> range:
        """The study's participants with first seed `seed` (sub-env i of every condition is `seed + i`)."""
        return range(seed, seed + self.participants)

    def validate_data(self, seed: int) -> None:
        """Refuse an unknown `--eating.data`, and a HARMONIC population that shares a participant with the
        study's (`seed`, ...)."""
        if self.data not in DATA:
            raise ValueError(f"--eating.data must be one of {list(DATA)}, got {self.data!r}.")
        if self.data == "harmonic":
            self.harmonic.validate("eating.harmonic")
            self.harmonic.check_disjoint(self.participant_seeds(seed), "eating.harmonic", "the study")


def feed_env_config(
    operator: OperatorConfig, num_modes: int, axes: int, time_limit_s: float = 15.0
) -> RobosuiteFeedConfig:
    """The Feed task as every condition evaluates it: the operator on, the trial's time limit, no
    rendering (no videos)."""
    env_cfg = RobosuiteFeedConfig(
        operator=operator, operator_axes=axes, num_modes=num_modes, render_mode=None
    )
    env_cfg.episode_length = round(time_limit_s * env_cfg.fps)
    return env_cfg


def condition_operator(operator: OperatorConfig, checkpoint: Path) -> OperatorConfig:
    """The operator of one condition: an operator that reads the interface's exact effect (one with an
    `interface` field, `--operator.type=expert`) is given that condition's checkpoint; others as they are."""
    if "interface" in {f.name for f in dataclasses.fields(operator)}:
        return dataclasses.replace(operator, interface=str(checkpoint))
    return operator


def assist_checkpoints(output_dir: Path, operator: OperatorConfig) -> dict[str, tuple[Path, int]]:
    """Make the four shared-autonomy checkpoints in `output_dir/models/<level>`; each level's checkpoint
    and number of modes."""
    checkpoints = {}
    for level in ASSIST_LEVELS:
        policy = SharedAutonomyConfig(assistance=level)
        env_cfg = feed_env_config(operator, num_modes=len(policy.modes), axes=policy.axes)
        path = make_interface(policy, env_cfg, output_dir / "models" / level)
        checkpoints[level] = (path, len(policy.modes))
    return checkpoints


def harmonic_demonstrations(
    output_dir: Path,
    checkpoints: dict[str, tuple[Path, int]],
    harmonic: HarmonicSettings,
    time_limit_s: float,
    axes: int = 2,
) -> LeRobotDataset:
    """The HARMONIC-style Feed dataset in `output_dir/datasets/robosuite_feed_harmonic`: the population
    (the default learning operator, whatever the study's `--operator`, so every condition and operator
    is compared on the same data) uses each level of `checkpoints` with the study's time limit."""
    levels = {
        level: (feed_env_config(default_operator_config(), modes, axes, time_limit_s), path)
        for level, (path, modes) in checkpoints.items()
    }
    return record_harmonic(output_dir / "datasets" / HARMONIC_NAME, levels, harmonic)


def eating_demonstrations(
    output_dir: Path, settings: EatingSettings, checkpoints: dict[str, tuple[Path, int]], seed: int
) -> LeRobotDataset:
    """The cVAE's training data of `--eating.data` (a finished recording is reused, an interrupted one
    continued)."""
    if settings.data == "harmonic":
        return harmonic_demonstrations(output_dir, checkpoints, settings.harmonic, settings.time_limit_s)
    return record_demonstrations(
        output_dir,
        "robosuite_feed",
        settings.demonstrations_env(),
        settings.demonstrations,
        seed,
        settings.workers,
        dart_noise=settings.dart_noise,
    )


def train_aligned_cvae(
    output_dir: Path, settings: EatingSettings, dataset: LeRobotDataset, seed: int, guard: str = "off"
) -> tuple[Path, dict]:
    """Train the cVAE on `dataset` (with `guard`: the `cvae_guarded` condition's, in `models/cvae_guarded`;
    the fast trainer fits the guard on its training split), align it with the stick; return its
    checkpoint and what was trained (metrics, alignment and the dataset's root). A checkpoint saved by
    an earlier run is reused."""
    path = output_dir / "models" / ("cvae" if guard == "off" else GUARDED)
    trained = saved_training(path)
    if trained is not None:
        return path, trained
    result = train_latent_policy(settings.cvae_config(guard), dataset, steps=settings.train_steps, seed=seed)
    env = RobosuiteFeedConfig().make_env().unwrapped
    env.reset(seed=seed)  # the plate's place sets the stick's "toward the plate": the same every run
    decoder = LatentDecoder(result.policy, result.preprocessor, result.postprocessor, env.max_joint_velocity)
    states = load_columns(dataset, [OBS_STATE])[OBS_STATE]
    picks = np.linspace(0, len(states) - 1, min(500, len(states))).round().astype(int)
    alignment = align(decoder, env, states[picks].double().numpy(), ALIGNMENT_TASKS["robosuite_feed"], 1 / 20)
    env.close()
    trained = {
        "train": result.metrics,
        "alignment": alignment,
        "dataset_root": str(dataset.root),
        "data": settings.data,
        "episodes": dataset.num_episodes,
        "frames": dataset.num_frames,
    }
    save_checkpoint(result, path, trained)
    return path, trained


def prepare_eating(
    output_dir: Path, settings: EatingSettings, operator: OperatorConfig, seed: int = 0
) -> tuple[dict[str, tuple[Path, int]], dict]:
    """Make the shared-autonomy checkpoints, record the cVAE's data and train it; returns each
    condition's checkpoint and number of modes, and what was trained."""
    checkpoints = assist_checkpoints(output_dir, operator)
    dataset = eating_demonstrations(output_dir, settings, checkpoints, seed)
    cvae_path, trained = train_aligned_cvae(output_dir, settings, dataset, seed)
    checkpoints = {"cvae": (cvae_path, 1), **checkpoints}
    if settings.guarded:
        guarded_path, trained[GUARDED] = train_aligned_cvae(
            output_dir, settings, dataset, seed, GUARDED_FALLBACK
        )
        config = settings.cvae_config(GUARDED_FALLBACK)
        modes = EndEffectorConfig(robot=config.guard_robot, modes=config.guard_modes).modes
        checkpoints[GUARDED] = (guarded_path, len(modes))
    return checkpoints, trained


def eating_conditions(
    checkpoints: dict[str, tuple[Path, int]],
    settings: EatingSettings,
    operator: OperatorConfig,
    seed: int = 0,
    output_dir: Path | None = None,
) -> dict[str, list[Trial]]:
    """Every condition with the same participants; returns the recorded trials per condition.

    With `output_dir`, each finished condition's trials are kept in `output_dir/conditions/<name>.json`,
    and a condition found there is not run again (`--resume=true`).
    """
    trials = {}
    for condition in tqdm(settings.conditions(), desc="eating study", unit="condition"):
        path, num_modes = checkpoints[condition]
        env_cfg = feed_env_config(
            condition_operator(operator, path), num_modes, settings.latent_dim, settings.time_limit_s
        )
        if condition == GUARDED:  # the env reports the guard's α: the trials' fallback share, hand-overs
            env_cfg.guard = str(path)
        saved = None if output_dir is None else output_dir / "conditions" / f"{condition}.json"
        if saved is not None and saved.is_file():  # finished by an earlier run (`--resume=true`)
            trials[condition] = read_trials(saved)
            continue
        trials[condition] = run_condition(
            env_cfg, path, settings.participants, settings.familiarization, settings.trials, start_seed=seed
        )
        if saved is not None:
            write_trials(trials[condition], saved)
    return trials
