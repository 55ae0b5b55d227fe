"""The eating study (paper §VI-A, HARMONIC-style): learned latent actions against shared autonomy.

From scratch and offline: make the four shared-autonomy checkpoints (No, Low, High and Full Assist),
record the Feed demonstrations (`--eating.data`: the scripted demonstrator's, or the HARMONIC-style trials
of a separate population using those four levels, `studies.harmonic`), train a 2-DoF cVAE with the fast
trainer, align it with the stick, then run every condition through LeRobot's `eval_policy_all` with the
same simulated participants (the expert control, `--operator.type=expert`, is given each condition's
checkpoint for its oracle). `--eating.extra_conditions='[cvae_guarded]'` adds `cvae_guarded`, the same
cVAE with the guard (docs/guard.md).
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
from lerobot_latent.policies.la_sa import LaSaConfig, LaSaPolicy
from lerobot_latent.policies.latent_action import LatentActionConfig
from lerobot_latent.policies.shared_autonomy import SharedAutonomyConfig
from lerobot_latent.runtime.decoder import BeliefDecoder, LatentDecoder
from lerobot_latent.studies.demonstrations import record_demonstrations, save_checkpoint, saved_training
from lerobot_latent.studies.harmonic import HARMONIC_NAME, HarmonicSettings, record_harmonic
from lerobot_latent.studies.parallel import run_conditions
from lerobot_latent.studies.rollouts import Trial, read_trials, write_trials
from lerobot_latent.tasks.robosuite import RobosuiteFeedConfig
from lerobot_latent.training.data import load_columns
from lerobot_latent.training.stick_alignment import ALIGNMENT_TASKS, align
from lerobot_latent.training.trainer import train_latent_policy

#: The study's conditions: ours, then the four HARMONIC shared-autonomy levels.
ASSIST_LEVELS = ("no_assist", "low_assist", "high_assist", "full_assist")
CONDITIONS = ("cvae", *ASSIST_LEVELS)
#: The guarded condition: the same cVAE trained with the guard (docs/guard.md).
GUARDED = "cvae_guarded"
#: Its guard's fallback: the stick drives the `end_effector` policy's Panda teleoperation in HARMONIC's
#: three modes (the shared-autonomy levels' modes), so the participant always has a way back.
GUARDED_FALLBACK = "end_effector"
#: Conditions a run adds only when asked (`--eating.extra_conditions`): `la_sa`, latent actions with
#: shared autonomy (Jeon, Losey and Sadigh, RSS 2020; docs/la_sa.md), and `cvae_guarded`.
EXTRA_CONDITIONS = ("la_sa", GUARDED)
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
        workers: Processes: of the recording, and of the conditions (one condition per process at a
            time; the trials do not depend on it).
        extra_conditions: Conditions run after `CONDITIONS`, with the same participants, only when listed
            here (`EXTRA_CONDITIONS`; e.g. `--eating.extra_conditions='[la_sa,cvae_guarded]'`): `la_sa` is
            trained on the cVAE's data with the cVAE's recipe and aligned with the stick at the uniform
            belief; `cvae_guarded` is the same cVAE (same data, recipe and seed) trained with
            `--policy.guard=end_effector` (docs/guard.md), its trials reporting `fallback_share` and
            `hand_overs`.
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
    extra_conditions: list[str] = field(default_factory=list)

    def demonstrations_env(self) -> RobosuiteFeedConfig:
        """The Feed task the demonstrations are recorded in (its perturbed starts)."""
        return RobosuiteFeedConfig(start_noise=self.start_noise)

    def cvae_recipe(self) -> dict:
        """The cVAE's model and training recipe, as policy config fields."""
        relabel = {}
        if self.relabel_copies:
            relabel = {
                "relabel_copies": self.relabel_copies,
                "relabel_sigma": self.relabel_sigma,
                "relabel_horizon": self.relabel_horizon,
                "relabel_task": "robosuite_feed",
            }
        return {"model": "cvae", "latent_dim": self.latent_dim, **relabel}

    def cvae_config(self, guard: str = "off") -> LatentActionConfig:
        """The study's cVAE, with its training recipe (`guard`: `--policy.guard`, the `cvae_guarded`
        condition's `end_effector`)."""
        return LatentActionConfig(**self.cvae_recipe(), guard=guard)

    def la_sa_config(self) -> LaSaConfig:
        """The `la_sa` condition's policy: the cVAE's recipe, the decoder also conditioned on the belief."""
        return LaSaConfig(**self.cvae_recipe())

    @property
    def conditions(self) -> tuple[str, ...]:
        """Every condition this run has: `CONDITIONS`, then `extra_conditions`."""
        return (*CONDITIONS, *self.extra_conditions)

    def participant_seeds(self, seed: int) -> range:
        """The study's participants with first seed `seed` (sub-env i of every condition is `seed + i`)."""
        return range(seed, seed + self.participants)

    def validate_data(self, seed: int) -> None:
        """Refuse an unknown `--eating.data`, and a HARMONIC population that shares a participant with the
        study's (`seed`, ...)."""
        if self.data not in DATA:
            raise ValueError(f"--eating.data must be one of {list(DATA)}, got {self.data!r}.")
        unknown = [name for name in self.extra_conditions if name not in EXTRA_CONDITIONS]
        if unknown or len(set(self.extra_conditions)) != len(self.extra_conditions):
            raise ValueError(
                f"--eating.extra_conditions takes each of {list(EXTRA_CONDITIONS)} at most once, got "
                f"{self.extra_conditions}."
            )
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
    output_dir: Path, settings: EatingSettings, dataset: LeRobotDataset, seed: int, name: str = "cvae"
) -> tuple[Path, dict]:
    """Train the cVAE (`name="la_sa"`: the `la_sa` policy; `"cvae_guarded"`: with the guard, which the
    fast trainer fits on its training split) on `dataset`, align it with the stick (`la_sa`
    at the uniform belief); return its checkpoint and what was trained (metrics, alignment and the
    dataset's root). A checkpoint saved by an earlier run is reused."""
    path = output_dir / "models" / name
    trained = saved_training(path)
    if trained is not None:
        return path, trained
    if name == "la_sa":
        config = settings.la_sa_config()
    else:
        config = settings.cvae_config(GUARDED_FALLBACK if name == GUARDED else "off")
    result = train_latent_policy(config, dataset, steps=settings.train_steps, seed=seed)
    env = RobosuiteFeedConfig().make_env().unwrapped
    env.reset(seed=seed)  # the plate's place sets the stick's "toward the plate": the same every run
    decoder_class = BeliefDecoder if isinstance(result.policy, LaSaPolicy) else LatentDecoder
    decoder = decoder_class(result.policy, result.preprocessor, result.postprocessor, env.max_joint_velocity)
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
    """Make the shared-autonomy checkpoints, record the cVAE's data and train it (and `la_sa` on the same
    data, if asked); returns each condition's checkpoint and number of modes, and what was trained (the
    cVAE's; `la_sa`'s under `"la_sa"`)."""
    checkpoints = assist_checkpoints(output_dir, operator)
    dataset = eating_demonstrations(output_dir, settings, checkpoints, seed)
    cvae_path, trained = train_aligned_cvae(output_dir, settings, dataset, seed)
    checkpoints = {"cvae": (cvae_path, 1), **checkpoints}
    if "la_sa" in settings.extra_conditions:
        la_sa_path, trained["la_sa"] = train_aligned_cvae(output_dir, settings, dataset, seed, "la_sa")
        checkpoints["la_sa"] = (la_sa_path, 1)
    if GUARDED in settings.extra_conditions:
        guarded_path, trained[GUARDED] = train_aligned_cvae(output_dir, settings, dataset, seed, GUARDED)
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

    The conditions run in `settings.workers` processes (`studies.parallel`). With `output_dir`, each
    finished condition's trials are kept in `output_dir/conditions/<name>.json`, and a condition found
    there is not run again (`--resume=true`).
    """
    trials, jobs = {}, []
    for condition in settings.conditions:
        path, num_modes = checkpoints[condition]
        env_cfg = feed_env_config(
            condition_operator(operator, path), num_modes, settings.latent_dim, settings.time_limit_s
        )
        if condition == GUARDED:  # the env reports the guard's α: the trials' fallback share, hand-overs
            env_cfg.guard = str(path)
        saved = _saved(output_dir, condition)
        if saved is not None and saved.is_file():  # finished by an earlier run (`--resume=true`)
            trials[condition] = read_trials(saved)
            continue
        sizes = {
            "participants": settings.participants,
            "familiarization": settings.familiarization,
            "trials": settings.trials,
            "start_seed": seed,
        }
        jobs.append((condition, env_cfg, path, sizes))
    progress = tqdm(
        total=len(settings.conditions), initial=len(trials), desc="eating study", unit="condition"
    )
    for condition, condition_trials in run_conditions(jobs, settings.workers):
        trials[condition] = condition_trials
        if output_dir is not None:
            write_trials(condition_trials, _saved(output_dir, condition))
        progress.update()
    progress.close()
    return {condition: trials[condition] for condition in settings.conditions}


def _saved(output_dir: Path | None, condition: str) -> Path | None:
    """Where a finished condition's trials are kept (`--resume=true`)."""
    return None if output_dir is None else output_dir / "conditions" / f"{condition}.json"
