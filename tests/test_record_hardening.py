"""Recording never touches what it did not write: symlinks in a root, foreign files, two recorders at once."""

import errno
import json
import signal
import subprocess
import sys
from unittest import mock

import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_latent.recording import episodes
from lerobot_latent.recording import record as record_module
from lerobot_latent.recording.commit import repair
from lerobot_latent.recording.lock import lock_path
from lerobot_latent.recording.record import record_dataset
from tests.conftest import record_sine
from tests.test_record_crash import committed_episodes, sine_config, start_recording, wait_for


def test_resume_through_a_symlinked_folder_is_refused_and_deletes_nothing(tmp_path):
    root, outside = tmp_path / "R", tmp_path / "O"
    record_sine(root, num_episodes=3)
    outside.mkdir()
    for path in (root / "data").iterdir():
        path.rename(outside / path.name)
    (root / "data").rmdir()
    (root / "data").symlink_to(outside)
    (outside / "precious.txt").write_text("keep me")
    (outside / "other_dataset").mkdir()
    (outside / "other_dataset" / "file-000.parquet").write_text("not ours")
    before = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*"))

    with pytest.raises(ValueError, match=r"symbolic link.*data"):
        record_dataset(sine_config(root, 5, resume=True))
    assert sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*")) == before
    assert (outside / "precious.txt").read_text() == "keep me"


def test_the_cli_refuses_a_symlinked_root_on_one_line(tmp_path):
    root = tmp_path / "R"
    record_sine(root, num_episodes=1)
    (tmp_path / "elsewhere").mkdir()
    (root / "meta" / "notes").symlink_to(tmp_path / "elsewhere")
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "lerobot_latent.recording.record",
            "--env.type=planar_sine",
            "--dataset.repo_id=local/crash",
            f"--dataset.root={root}",
            "--dataset.num_episodes=2",
            "--resume=true",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    assert "symbolic link" in result.stderr.strip().splitlines()[-1]


def test_repair_keeps_files_the_recorder_did_not_write(tmp_path):
    root = tmp_path / "R"
    record_sine(root, num_episodes=2)
    mine = [
        root / "data" / "notes.txt",
        root / "data" / "chunk-000" / "backup.parquet",
        root / "mine" / "a.txt",
        root / "tmp_my_files" / "b.mp4",
        root / "images" / "sketch.png",
    ]
    for path in mine:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("user's")
    # The episode in progress at a kill: a data file of the next episode, which the recorder wrote.
    (root / "data" / "chunk-000" / "file-002.parquet").write_bytes(b"PAR1 no footer")
    assert repair(root).episodes == 2
    assert all(path.read_text() == "user's" for path in mine)
    assert not (root / "data" / "chunk-000" / "file-002.parquet").exists()


def test_a_resumed_root_without_episodes_keeps_foreign_files(tmp_path):
    root = tmp_path / "R"
    failing = mock.patch("lerobot_latent.recording.episodes.record_episode", return_value=False)
    with failing, pytest.raises(RuntimeError):
        record_dataset(sine_config(root, 1, max_attempts_factor=1.0))
    (root / "mine.txt").write_text("user's")
    with pytest.raises(FileExistsError, match="mine.txt"):
        record_dataset(sine_config(root, 1, resume=True))
    assert (root / "mine.txt").read_text() == "user's"


@pytest.mark.parametrize("resume", [False, True])
def test_a_second_recorder_into_the_same_root_is_refused_naming_the_first(tmp_path, resume, capsys):
    root, flag = tmp_path / "R", f"--resume={str(resume).lower()}"
    if resume:
        record_sine(root, num_episodes=1)
    first = start_recording(root, "--dataset.num_episodes=100000", flag)
    argv = ["lerobot-latent-record", "--env.type=planar_sine", "--dataset.repo_id=local/crash",
            f"--dataset.root={root}", "--dataset.num_episodes=3", flag]  # fmt: skip
    try:
        wait_for(lambda: committed_episodes(root) >= 2)
        # Paused, the first recorder still holds the root (and does not pile up episodes to finalize).
        first.send_signal(signal.SIGSTOP)
        with mock.patch.object(sys, "argv", argv), pytest.raises(SystemExit) as second:
            record_module.main()
    finally:
        first.send_signal(signal.SIGINT)
        first.send_signal(signal.SIGCONT)
        first.wait(timeout=120)
    assert second.value.code == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert f"pid {first.pid}" in last and "another lerobot-latent-record" in last
    assert first.returncode == 0
    assert LeRobotDataset("local/crash", root=root).num_episodes >= 1
    assert not lock_path(root).exists()


def test_a_full_disk_during_recording_is_one_line_and_the_root_resumes(tmp_path, capsys):
    root = tmp_path / "R"
    real_save, saves = episodes.save_episode, []

    def fills_up(dataset):
        saves.append(dataset)
        if len(saves) == 3:
            raise OSError(errno.ENOSPC, "No space left on device")
        real_save(dataset)

    argv = ["lerobot-latent-record", "--env.type=planar_sine", "--dataset.repo_id=local/crash",
            f"--dataset.root={root}", "--dataset.num_episodes=4"]  # fmt: skip
    disk_full = mock.patch.object(episodes, "save_episode", fills_up)
    with mock.patch.object(sys, "argv", argv), disk_full, pytest.raises(SystemExit) as stop:
        record_module.main()
    assert stop.value.code == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert "No space left on device" in last and "--resume=true" in last and str(root) in last
    assert LeRobotDataset("local/crash", root=root).num_episodes == 2
    record_dataset(sine_config(root, 4, resume=True))
    assert LeRobotDataset("local/crash", root=root).num_episodes == 4


def test_a_resumed_recording_has_the_statistics_of_an_uninterrupted_one(tmp_path):
    record_sine(tmp_path / "whole", num_episodes=4)
    record_sine(tmp_path / "resumed", num_episodes=1)  # what an interruption after one episode leaves
    record_dataset(sine_config(tmp_path / "resumed", 4, resume=True))
    whole, resumed = ((tmp_path / name / "meta" / "stats.json").read_text() for name in ("whole", "resumed"))
    assert json.loads(resumed) == json.loads(whole)
