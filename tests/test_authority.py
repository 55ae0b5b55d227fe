"""Goal-ward authority on a planar task with a known answer: an end-effector stick moving (x, y)."""

import numpy as np
import pytest

from lerobot_latent.checkpoints.make_interface import make_interface
from lerobot_latent.evaluation.authority import band_edges, goal_ward_speed, measure_authority, stick_grid
from lerobot_latent.policies.end_effector.configuration_end_effector import EndEffectorConfig
from lerobot_latent.tasks.planar.configs import PlanarSineEnvConfig
from lerobot_latent.training.data import episode_indices, load_columns

SPEED = 0.4  # the end-effector interface's speed per stick axis at full deflection (units/s)


def test_goal_ward_speed_is_the_best_input_toward_the_goal():
    grid = stick_grid(2, 3)
    assert grid.shape == (9, 2) and {tuple(row) for row in grid} >= {(-1, -1), (0, 0), (1, 1)}
    motion = grid * 0.1  # one step of 0.1 s moves the point by the stick times 1 unit/s
    assert goal_ward_speed(motion, np.zeros(2), np.array([0.0, 5.0]), 0.1) == pytest.approx(1.0)
    assert goal_ward_speed(motion, np.zeros(2), np.array([3.0, 3.0]), 0.1) == pytest.approx(np.sqrt(2))
    assert band_edges(2.4) == [0.0, 1.0, 2.0, 2.4, 3.5999999999999996, 4.8, float("inf")]


@pytest.fixture(scope="module")
def end_effector_sine(tmp_path_factory):
    env_cfg = PlanarSineEnvConfig(operator_axes=2, render_mode=None)
    policy = EndEffectorConfig(robot="planar", modes=[["x", "y"]], linear_speed=SPEED, fps=env_cfg.fps)
    return make_interface(policy, env_cfg, tmp_path_factory.mktemp("ee") / "interface"), env_cfg


@pytest.mark.parametrize("min_speed, expected", [(0.9 * SPEED, 1.0), (1.5 * SPEED, 0.0)])
def test_an_end_effector_stick_has_authority_in_every_band(
    sine_dataset, end_effector_sine, min_speed, expected
):
    # The stick moves the tip at SPEED per axis wherever the arm is, so the best grid input's goal-ward
    # speed lies between SPEED (goal along an axis) and √2·SPEED (along a diagonal) in every band (a
    # little outside: the interface linearizes the arm's kinematics over one step).
    checkpoint, env_cfg = end_effector_sine
    states = load_columns(sine_dataset, ["observation.state"])["observation.state"].double().numpy()
    result = measure_authority(
        checkpoint, env_cfg, states, episode_indices(sine_dataset), per_band=8, min_speed=min_speed, layouts=2
    )
    bands = result.bands()
    assert len(bands) == len(result.edges) - 1 and all(band["states"] == 8 for band in bands)
    assert result.novelty[-1] > 0 and max(result.novelty) > 2 * result.threshold  # past the threshold
    assert [band["fraction"] for band in bands] == [expected] * len(bands)
    speeds = result.speeds[np.isfinite(result.speeds)]
    assert speeds.min() > 0.9 * SPEED and speeds.max() < 1.05 * np.sqrt(2) * SPEED, (
        speeds.min(),
        speeds.max(),
    )


def test_a_missing_dataset_root_is_one_line_naming_it(tmp_path):
    import subprocess
    import sys

    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "lerobot_latent.evaluation.authority",
            "--policy_path=/nonexistent",
            "--env.type=planar_sine",
            f"--dataset_root={tmp_path / 'nope'}",
            f"--output_dir={tmp_path / 'out'}",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode != 0 and "Traceback" not in result.stderr
    assert str(tmp_path / "nope") in result.stderr.strip().splitlines()[-1]
    assert not (tmp_path / "out").exists()
