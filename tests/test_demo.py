"""`lerobot-latent-demo` (`make demo`) on a tiny budget: every output is written and loads."""

import json
import subprocess
import sys
from unittest import mock

from lerobot_latent import LatentController
from lerobot_latent.demo import demo
from lerobot_latent.foundations.cli import run_cli


def test_demo_writes_table_figure_and_checkpoints(tmp_path, capsys):
    out = tmp_path / "demo"
    cmd = [
        sys.executable,
        "-m",
        "lerobot_latent.demo",
        f"--output_dir={out}",
        "--steps=100",
        "--num_episodes=6",
    ]
    result = subprocess.run(cmd, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "| cVAE |" in result.stdout and "% of PCA" in result.stdout
    accuracy = json.loads((out / "accuracy.json").read_text())
    assert set(accuracy) == {"pca", "ae", "vae", "cae", "cvae"}
    assert (out / "sine_latent_actions.png").stat().st_size > 10_000
    LatentController.from_pretrained(out / "models" / "cvae" / "pretrained_model")
    # A second run (in this process, through the CLI's own `run_cli`) reuses the recorded dataset instead
    # of refusing or overwriting it.
    with mock.patch.object(sys, "argv", cmd[2:]):
        run_cli(demo)
    assert "Reusing the Sine dataset" in capsys.readouterr().out
