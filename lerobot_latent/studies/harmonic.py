"""A HARMONIC-style Feed dataset: demonstrations that are the trials of people using shared autonomy.

The paper trained its eating cVAE on the HARMONIC dataset (Newman et al. 2018): 24 people who fed
themselves with the robot under the four shared-autonomy levels (No, Low, High and Full Assist). Here a
simulated population does the same, through the eating study's own path: each participant uses each
level's checkpoint through `rollouts.run_records` (LeRobot's `eval_policy_all` on the Feed env with the
operator), with `familiarization` unrecorded trials, then `trials` recorded ones, a fresh operator per
level (as every condition of the study meets fresh copies of its people).

**What is kept.** What a person would keep as a demonstration of the task: a recorded trial in which done
was pressed with the fork over the intended morsel (the study's `success`, `rollouts.measure`). Practice
trials, timeouts and presses elsewhere are dropped. Every kept trial becomes one episode with the
scripted Feed demonstrations' features (`observation.state`, `observation.environment_state`, `action`,
`goal`, the task string): each frame is the state the person saw and the action the env was given at
that step (the shared-autonomy policy's joint velocities; its gripper entry is 0, no press, which like
the demonstrator's +1 keeps the fingers closed on the fork).

**Seeds.** Participant `i` is `seed + i` (`HarmonicSettings.seed`, 2000: disjoint from every study's
participants, 0, 1, ..., and from `scripts/eating_recipe.py`'s validation population 1000-1004; a study
refuses an overlap). Its trials in every level have the reset seeds `seed + i·n + k` (practice, k <
`familiarization`) and `seed + i·n + k + RECORDED_SEED_OFFSET` (recorded, k < `trials`), `n = max(
familiarization, trials)`: no two participants share a trial, and trial k of a participant asks for the
same morsel in every level.

**Crash safety.** One *session* (one participant in one level) is the unit of work: its kept trials are
saved, then committed with the recording's commit record (`recording.commit`; its attempt count counts
the sessions done). A kill loses at most the session in progress, and a rerun continues after the last
committed one; a session's trials depend on what the participant learned in its earlier trials, so it is
redone whole, with the same result. `meta/harmonic_trials.json` lists every recorded trial of the
committed sessions (participant, level, seed, steps, done pressed, success, reached, and the episode
index of a kept one, else `null`).
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE
from tqdm import tqdm

from lerobot_latent.operators.env import EpisodeRecord
from lerobot_latent.recording.card import write_card
from lerobot_latent.recording.commit import commit, remove_recording, repair
from lerobot_latent.recording.episodes import (
    GOAL,
    create_dataset,
    dataset_features,
    open_committed,
    save_episode,
)
from lerobot_latent.recording.lock import root_lock
from lerobot_latent.studies.rollouts import measure, run_records
from lerobot_latent.tasks.base import LatentTaskConfig

#: The dataset's folder under a study's `datasets/` (repo id `local/<name>`).
HARMONIC_NAME = "robosuite_feed_harmonic"
#: The trial log, inside the dataset root.
TRIALS_PATH = Path("meta/harmonic_trials.json")
#: The dataset card's first sentence.
ORIGIN = (
    "HARMONIC-style demonstrations of the `robosuite_feed` task of lerobot-latent (a LeRobot policy "
    "plugin): the successful trials of a simulated population using the four shared-autonomy levels, "
    "recorded with `lerobot_latent.studies.harmonic` for learning latent actions (Losey et al., ICRA 2020)."
)


@dataclass
class HarmonicSettings:
    """The simulated HARMONIC population (`--eating.harmonic.*`).

    Args:
        seed: The first participant's seed; participant i is `seed + i`. Must be disjoint from the
            participants of every study run on its data (the eating study's `--seed` ... `--seed +
            participants - 1`; `scripts/eating_recipe.py`'s validation population 1000-1004).
        participants: People in the population; each uses every shared-autonomy level.
        familiarization: Unrecorded practice trials per participant and level.
        trials: Recorded trials per participant and level (the HARMONIC protocol's five); the successful
            ones are kept. The default 4 × 4 × 5 = 80 trials match the 80 scripted demonstrations.
    """

    seed: int = 2000
    participants: int = 4
    familiarization: int = 3
    trials: int = 5

    def participant_seeds(self) -> range:
        """The population's participant seeds."""
        return range(self.seed, self.seed + self.participants)

    def trial_start(self, participant: int) -> int:
        """The reset seed of participant index `participant`'s first practice trial (module docstring)."""
        return self.seed + participant * max(self.familiarization, self.trials, 1)

    def validate(self, flag: str) -> None:
        """Refuse sizes that record nothing, naming `--<flag>.*`."""
        if self.participants < 1 or self.trials < 1:
            raise ValueError(
                f"--{flag}.participants and --{flag}.trials must be at least 1, got {self.participants} and "
                f"{self.trials}."
            )
        if self.familiarization < 0 or self.seed < 0:
            raise ValueError(
                f"--{flag}.familiarization and --{flag}.seed must be non-negative, got "
                f"{self.familiarization} and {self.seed}."
            )

    def check_disjoint(self, participants: range, flag: str, who: str) -> None:
        """Refuse a population that shares a participant with `participants` (those of `who`)."""
        shared = sorted(set(self.participant_seeds()) & set(participants))
        if shared:
            raise ValueError(
                f"--{flag}.seed={self.seed}: the HARMONIC population (participants {self.seed}-"
                f"{self.seed + self.participants - 1}) shares participants {shared[:5]} with {who} "
                f"({participants.start}-{participants.stop - 1}); give --{flag}.seed a disjoint range, "
                "e.g. 2000."
            )

    def recorder(self, levels: dict[str, tuple[LatentTaskConfig, Path]]) -> dict[str, Any]:
        """What the recorded trials depend on, kept in the commit record (a resume must match it): these
        settings, and each level's operator and time limit, in order."""
        return dataclasses.asdict(self) | {
            "levels": [
                [name, env_cfg.operator.type, env_cfg.episode_length] for name, (env_cfg, _) in levels.items()
            ]
        }


def trial_frames(record: EpisodeRecord, features: dict[str, dict]) -> Iterator[dict[str, Any]]:
    """The frames of one trial as a demonstration: per step, the state the person saw and the action the
    env was given, with the trial's goal and task string."""
    goal = np.asarray(record.goal, dtype=np.float32)
    for step, action in enumerate(record.actions):
        frame = {
            OBS_STATE: record.robot_state[step],
            ACTION: np.asarray(action, dtype=np.float32),
            GOAL: goal,
            "task": record.task,
        }
        if OBS_ENV_STATE in features:
            frame[OBS_ENV_STATE] = record.environment_state[step]
        yield frame


def read_trial_log(root: Path) -> list[dict[str, Any]]:
    """The trials of the committed sessions (`meta/harmonic_trials.json`), empty if none."""
    path = Path(root) / TRIALS_PATH
    return json.loads(path.read_text()) if path.is_file() else []


def _write_trial_log(root: Path, trials: list[dict[str, Any]]) -> None:
    path = root / TRIALS_PATH
    staging = path.with_name(f".{path.name}.tmp")
    staging.write_text(json.dumps(trials, indent=1))
    os.replace(staging, path)


def _open(
    root: Path, env_cfg: LatentTaskConfig, features: dict, recorder: dict
) -> tuple[LeRobotDataset, int]:
    """The dataset at `root` and the sessions it has committed: a new one, or one repaired back to its
    last commit (a root whose commit holds no episode is recorded afresh; its sessions are redone)."""
    repo_id = f"local/{root.name}"
    if root.exists():
        state = repair(root)
        if state.recorder != recorder:
            raise ValueError(
                f"{root} was recorded with {state.recorder}, not {recorder}; resume with the same "
                "--eating.harmonic.* and --eating.time_limit_s, or record into a new output_dir."
            )
        if state.episodes > 0:
            dataset = open_committed(env_cfg, features, repo_id, root, video=False)
            _write_trial_log(root, [t for t in read_trial_log(root) if t["session"] < state.attempts])
            return dataset, state.attempts
        (root / TRIALS_PATH).unlink(missing_ok=True)
        remove_recording(root)
    dataset = create_dataset(env_cfg, features, repo_id, root, video=False)
    commit(dataset, 0, recorder)
    return dataset, 0


def record_harmonic(
    root: Path, levels: dict[str, tuple[LatentTaskConfig, Path]], settings: HarmonicSettings
) -> LeRobotDataset:
    """Record the population's kept trials into the LeRobot dataset at `root` (module docstring), or
    continue an interrupted recording there; return the dataset.

    `levels`: per shared-autonomy level (in the order each participant uses them), the Feed env config
    with the population's operator (`eating.feed_env_config`) and the level's checkpoint. Raises
    `RuntimeError` if the population keeps no trial at all.
    """
    settings.validate("eating.harmonic")
    root = Path(root)
    env_cfg = next(iter(levels.values()))[0]
    recorder = settings.recorder(levels)
    raw = env_cfg.make_env()
    observation, _ = raw.reset(seed=0)
    features = dataset_features(env_cfg, raw, env_cfg.make_demonstrator(), observation)
    raw.close()
    sessions = [(i, level) for i in range(settings.participants) for level in levels]
    root.parent.mkdir(parents=True, exist_ok=True)
    with root_lock(root):
        dataset, done = _open(root, env_cfg, features, recorder)
        log = read_trial_log(root)
        progress = tqdm(total=len(sessions), initial=done, desc="record HARMONIC-style Feed", unit="session")
        try:
            for session in range(done, len(sessions)):
                participant, level = sessions[session]
                log += _record_session(dataset, features, levels, settings, session, participant, level)
                _write_trial_log(root, log)  # ahead of the commit: a resume drops sessions not committed
                commit(dataset, session + 1, recorder)
                progress.update()
                progress.set_postfix(kept=f"{sum(t['success'] for t in log)}/{len(log)} trials")
        finally:
            progress.close()
            dataset.finalize()
    if dataset.num_episodes == 0:
        raise RuntimeError(
            f"No HARMONIC-style trial was kept ({len(log)} recorded, none with done pressed over the "
            f"morsel); {root} holds no episode. Give the population more trials (--eating.harmonic.trials)."
        )
    write_card(dataset.meta, env_cfg.type, ORIGIN)
    return LeRobotDataset(dataset.repo_id, root=root)


def _record_session(
    dataset: LeRobotDataset,
    features: dict,
    levels: dict[str, tuple[LatentTaskConfig, Path]],
    settings: HarmonicSettings,
    session: int,
    participant: int,
    name: str,
) -> list[dict[str, Any]]:
    """Participant index `participant`'s trials with level `name`; saves the kept ones as episodes and
    returns their log."""
    env_cfg, checkpoint = levels[name]
    seed = settings.seed + participant
    env_cfg = dataclasses.replace(env_cfg, participant=seed)
    start = settings.trial_start(participant)
    records = run_records(env_cfg, checkpoint, 1, settings.familiarization, settings.trials, start)
    log = []
    for record in records:
        trial = measure(record, 1.0 / env_cfg.fps)
        episode = None
        if trial.success:
            for frame in trial_frames(record, features):
                dataset.add_frame(frame)
            save_episode(dataset)
            episode = dataset.num_episodes - 1
        log.append(
            {
                "session": session,
                "participant": record.participant,
                "level": name,
                "seed": record.seed,
                "steps": record.steps,
                "done_pressed": record.done_pressed,
                "success": trial.success,
                "reached": trial.reached,
                "episode_index": episode,
            }
        )
    return log
