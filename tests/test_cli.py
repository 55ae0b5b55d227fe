"""A flag that a command's config refuses ends with the config's own message, not a traceback."""

import sys

import pytest
from draccus.utils import ParsingError

from lerobot_latent.cli import run_cli


@pytest.mark.parametrize(
    ("module", "argv", "message"),
    [
        ("lerobot_latent.studies.study", ["--study=foo"], "--study must be one of"),
        (
            "lerobot_latent.recording.record",
            ["--env.type=robosuite_cook", "--env.subtask=x"],
            "Unknown --env.subtask",
        ),
        ("lerobot_latent.interfaces.make_interface", [], "Missing required field(s) `env`"),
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
