"""An interrupted study stops with one line, and `--resume=true` finishes it with the results of an
uninterrupted run."""

import dataclasses
import json
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lerobot_latent.studies.rollouts import Trial, read_trials, write_trials
from lerobot_latent.studies.study import StudyConfig
from tests.test_record_crash import committed_episodes, wait_for

#: A tiny eating study: 2 participants, 1 trial each, 4 demonstrations (two recording workers).
FLAGS = [
    "--study=eating",
    "--quick=true",
    "--eating.participants=2",
    "--eating.trials=1",
    "--eating.familiarization=0",
    "--eating.demonstrations=4",
    "--eating.train_steps=50",
    "--eating.time_limit_s=2",
]
STUDY = [sys.executable, "-m", "lerobot_latent.studies.study", *FLAGS]


def start_study(output_dir: Path, log: Path, *flags: str) -> subprocess.Popen:
    return subprocess.Popen(
        [*STUDY, f"--output_dir={output_dir}", *flags], stdout=subprocess.DEVNULL, stderr=log.open("w")
    )


def results(output_dir: Path) -> tuple:
    return json.loads((output_dir / "results.json").read_text()), json.loads(
        (output_dir / "trials.json").read_text()
    )


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory) -> Path:
    output_dir = tmp_path_factory.mktemp("study") / "uninterrupted"
    subprocess.run([*STUDY, f"--output_dir={output_dir}"], check=True, capture_output=True, timeout=900)
    return output_dir


def recording_started(output_dir: Path) -> bool:
    """The interrupted run used to end in an OfflineModeIsEnabled traceback: the interrupted recording's
    episodes wait in its shards, and its root, missing, was looked up on the Hub."""
    return committed_episodes(output_dir / "datasets" / ".robosuite_feed.shards" / "shard_0") >= 1


def test_an_interrupted_study_resumes_to_the_uninterrupted_results(uninterrupted, tmp_path):
    output_dir, log = tmp_path / "study", tmp_path / "stderr.txt"
    process = start_study(output_dir, log)
    wait_for(lambda: recording_started(output_dir) or process.poll() is not None, timeout=600)
    assert process.poll() is None, "the study ended before it could be interrupted"
    process.send_signal(signal.SIGINT)
    assert process.wait(timeout=300) == 130
    stderr = log.read_text()
    assert "Traceback" not in stderr and "OfflineModeIsEnabled" not in stderr
    assert "--resume=true" in stderr.strip().splitlines()[-1]

    refused = subprocess.run(
        [*STUDY, f"--output_dir={output_dir}"], capture_output=True, text=True, timeout=300
    )
    assert refused.returncode == 2 and "--resume=true" in refused.stderr
    resumed = start_study(output_dir, log, "--resume=true")
    assert resumed.wait(timeout=900) == 0, log.read_text()[-3000:]
    assert results(output_dir) == results(uninterrupted)


def test_a_study_resumes_from_its_trained_cvae_and_finished_conditions(uninterrupted, tmp_path):
    """A run stopped after some conditions (here: their files kept, the rest removed) reruns only what is
    missing, and reuses the trained cVAE and the finished conditions' trials."""
    output_dir = tmp_path / "study"
    shutil.copytree(uninterrupted, output_dir)
    for name in ("results.json", "trials.json", "results.md", "run.json"):
        (output_dir / name).unlink()
    kept, removed = output_dir / "conditions" / "cvae.json", output_dir / "conditions" / "high_assist.json"
    removed.unlink()
    stamps = {
        path: path.stat().st_mtime_ns for path in (kept, output_dir / "models" / "cvae" / "config.json")
    }
    subprocess.run([*STUDY, f"--output_dir={output_dir}", "--resume=true"], check=True, timeout=900)
    assert {path: path.stat().st_mtime_ns for path in stamps} == stamps  # reused, not redone
    assert removed.is_file()
    assert results(output_dir) == results(uninterrupted)


def test_kept_trials_read_back_exactly(tmp_path):
    trial = Trial(
        3, True, 1.25, 0.1 + 0.2, 1 / 3, np.random.default_rng(0).normal(size=(4, 3)),
        np.zeros((0, 8), np.float32), {"style": 0.7}, (0.5, -1.0), {"style": 0.9}, {"style": 0.1},
    )  # fmt: skip
    write_trials([trial, trial], tmp_path / "conditions" / "cvae.json")
    (first, _) = read_trials(tmp_path / "conditions" / "cvae.json")
    for field in dataclasses.fields(Trial):
        np.testing.assert_array_equal(getattr(first, field.name), getattr(trial, field.name), strict=True)


def test_resume_and_overwrite_together_are_refused():
    with pytest.raises(ValueError, match="pass one"):
        StudyConfig(resume=True, overwrite=True)
