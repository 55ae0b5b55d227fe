"""A flag that a command's config refuses ends with the config's own message, not a traceback."""

import sys

import pytest
from draccus.utils import ParsingError

from lerobot_latent.foundations.cli import run_cli


@pytest.mark.parametrize(
    ("module", "argv", "message"),
    [
        ("lerobot_latent.studies.study", ["--study=foo"], "--study must be one of"),
        (
            "lerobot_latent.recording.record",
            ["--env.type=robosuite_cook", "--env.subtask=x"],
            "Unknown --env.subtask",
        ),
        ("lerobot_latent.checkpoints.make_interface", [], "Missing required field(s) `env`"),
        ("lerobot_latent.evaluation.reproduce", ["--zero_input_weight=-1"], "--zero_input_weight must be"),
        (
            "lerobot_latent.evaluation.reproduce",
            ["--seeds_per_job=ten"],
            "`seeds_per_job`: Couldn't parse 'ten' into an int",
        ),
    ],
)
def test_refused_flags_print_the_message_and_exit_2(module, argv, message, monkeypatch, capsys):
    import importlib

    monkeypatch.setattr(sys, "argv", ["lerobot-latent-x", *argv])
    with pytest.raises(SystemExit) as stop:
        importlib.import_module(module).main()
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert f"lerobot-latent-x: error: {message}" in err and "Traceback" not in err


@pytest.mark.parametrize(
    ("module", "argv", "message"),
    [
        ("lerobot_latent.studies.study", ["--study=eating", "--output_dir={full}"], "is not empty"),
        (
            "lerobot_latent.evaluation.reproduce",
            ["--output_dir={full}", "--resume=true"],
            "is not a lerobot-latent-reproduce run",
        ),
        (
            "lerobot_latent.training.train",
            ["--dataset.repo_id=local/x", "--dataset.root={empty}/missing", "--output_dir={empty}/out"],
            "does not exist",
        ),
    ],
)
def test_usage_errors_while_running_print_the_message_and_exit_2(
    module, argv, message, tmp_path, monkeypatch, capsys
):
    """Errors in what was asked that a command finds once it runs (an output folder that is not empty,
    a run folder or dataset that is not there) end the same way as a refused flag."""
    import importlib

    full, empty = tmp_path / "full", tmp_path / "empty"
    full.mkdir()
    (full / "notes.txt").write_text("keep me")
    empty.mkdir()
    argv = [arg.format(full=full, empty=empty) for arg in argv]
    monkeypatch.setattr(sys, "argv", ["lerobot-latent-x", *argv])
    with pytest.raises(SystemExit) as stop:
        importlib.import_module(module).main()
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "lerobot-latent-x: error: " in err and message in err and "Traceback" not in err
    assert (full / "notes.txt").read_text() == "keep me"


def test_other_failures_keep_their_traceback():
    def broken_config():
        try:
            raise TypeError("a bug")
        except TypeError as bug:
            raise ParsingError("Couldn't instantiate class X") from bug

    with pytest.raises(ParsingError):
        run_cli(broken_config)

    def failing_command():
        raise RuntimeError("not a config error")

    with pytest.raises(RuntimeError, match="not a config error"):
        run_cli(failing_command)
