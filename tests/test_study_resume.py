"""An interrupted study stops with one line, and `--resume=true` finishes it with the results of an
uninterrupted run."""

import dataclasses
import json
import shutil
import signal
import subprocess
import sys
from pathlib import Path
from unittest import mock

import numpy as np
import pytest

from lerobot_latent.foundations.cli import run_cli
from lerobot_latent.studies.rollouts import Trial, read_trials, write_trials
from lerobot_latent.studies.study import StudyConfig, study_cli
from tests.conftest import TINY_EATING
from tests.test_record_crash import committed_episodes, wait_for


def start_study(output_dir: Path, log: Path, *flags: str) -> subprocess.Popen:
    return subprocess.Popen(
        [*TINY_EATING, f"--output_dir={output_dir}", *flags], stdout=subprocess.DEVNULL, stderr=log.open("w")
    )


def results(output_dir: Path) -> tuple:
    return json.loads((output_dir / "results.json").read_text()), json.loads(
        (output_dir / "trials.json").read_text()
    )


def recording_started(output_dir: Path) -> bool:
    """The interrupted run used to end in an OfflineModeIsEnabled traceback: the interrupted recording's
    episodes wait in its shards, and its root, missing, was looked up on the Hub."""
    return committed_episodes(output_dir / "datasets" / ".robosuite_feed.shards" / "shard_0") >= 1


def test_an_interrupted_study_resumes_to_the_uninterrupted_results(tiny_eating_study, tmp_path, capsys):
    output_dir, log = tmp_path / "study", tmp_path / "stderr.txt"
    process = start_study(output_dir, log)
    wait_for(lambda: recording_started(output_dir) or process.poll() is not None, timeout=600)
    assert process.poll() is None, "the study ended before it could be interrupted"
    process.send_signal(signal.SIGINT)
    assert process.wait(timeout=300) == 130
    stderr = log.read_text()
    assert "Traceback" not in stderr and "OfflineModeIsEnabled" not in stderr
    assert "--resume=true" in stderr.strip().splitlines()[-1]

    # The same command again is refused (in this process: the CLI's own `run_cli`), naming the flag.
    argv = [*TINY_EATING[2:], f"--output_dir={output_dir}"]
    with mock.patch.object(sys, "argv", argv), pytest.raises(SystemExit) as refused:
        run_cli(study_cli)
    assert refused.value.code == 2 and "--resume=true" in capsys.readouterr().err
    resumed = start_study(output_dir, log, "--resume=true")
    assert resumed.wait(timeout=900) == 0, log.read_text()[-3000:]
    assert results(output_dir) == results(tiny_eating_study)


def test_a_study_resumes_from_its_trained_cvae_and_finished_conditions(tiny_eating_study, tmp_path):
    """A run stopped after some conditions (here: their files kept, the rest removed) reruns only what is
    missing, and reuses the trained cVAE and the finished conditions' trials."""
    output_dir = tmp_path / "study"
    shutil.copytree(tiny_eating_study, output_dir)
    for name in ("results.json", "trials.json", "results.md", "run.json"):
        (output_dir / name).unlink()
    kept, removed = output_dir / "conditions" / "cvae.json", output_dir / "conditions" / "high_assist.json"
    removed.unlink()
    stamps = {
        path: path.stat().st_mtime_ns for path in (kept, output_dir / "models" / "cvae" / "config.json")
    }
    subprocess.run([*TINY_EATING, f"--output_dir={output_dir}", "--resume=true"], check=True, timeout=900)
    assert {path: path.stat().st_mtime_ns for path in stamps} == stamps  # reused, not redone
    assert removed.is_file()
    assert results(output_dir) == results(tiny_eating_study)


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
