"""One PNG per task in the spirit of the paper's Figs. 2–5, drawn from the seed-0 models."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from lerobot.datasets.lerobot_dataset import LeRobotDataset  # noqa: E402
from lerobot.utils.constants import OBS_STATE  # noqa: E402

from lerobot_latent.checkpoints.latent_checkpoint import load_checkpoint  # noqa: E402
from lerobot_latent.evaluation.evaluate import one_step, reach_rollouts  # noqa: E402
from lerobot_latent.evaluation.tasks import TASKS  # noqa: E402
from lerobot_latent.runtime.decoder import LatentDecoder, rollout  # noqa: E402
from lerobot_latent.tasks.planar import kinematics  # noqa: E402
from lerobot_latent.tasks.planar.rendering import draw_arms  # noqa: E402
from lerobot_latent.training.data import load_columns  # noqa: E402

LATENT_COLORS = plt.get_cmap("viridis")
#: The models every figure compares.
FIGURE_MODELS = ("vae", "cvae")


def _decoder(output_dir: Path, task: str, model: str, env) -> LatentDecoder:
    checkpoint = load_checkpoint(output_dir / "models" / task / model)
    return LatentDecoder(
        checkpoint.policy, checkpoint.preprocessor, checkpoint.postprocessor, env.max_joint_velocity
    )


def _constant_rollout(
    decoder: LatentDecoder, q0: np.ndarray, z: np.ndarray, steps: int, dt: float
) -> np.ndarray:
    latents = torch.as_tensor(z, dtype=torch.float32).expand(1, steps, -1)
    with torch.no_grad():
        states = rollout(decoder, torch.as_tensor(q0, dtype=torch.float32)[None], latents, dt)
    return states[0].double().numpy()


def _frame(ax, env, title: str) -> None:
    ax.set_title(title, fontsize=9)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def _draw_rollout(ax, env, states: np.ndarray, snapshots: int = 6) -> None:
    for i, index in enumerate(np.linspace(0, len(states) - 1, snapshots).round().astype(int)):
        draw_arms(ax, env, states[index], color="tab:blue", alpha=0.2 + 0.8 * i / (snapshots - 1))
    for arm in range(env.n_arms):
        path = kinematics.end_effector(env.arm_joints(states)[:, arm], env.link_length, env.bases[arm])
        ax.plot(path[:, 0], path[:, 1], color="tab:red", lw=1.5)


def sine_figure(output_dir: Path, env, states: np.ndarray) -> plt.Figure:
    task = TASKS["planar_sine"]
    fig, axes = plt.subplots(1, 4, figsize=(16, 4))
    cvae = _decoder(output_dir, "planar_sine", "cvae", env)
    grid = np.linspace(-1, 1, 11)
    coordinate = task.coordinate(env, states)
    picks = [int(np.argmin(np.abs(coordinate - x))) for x in (-0.9, 0.0, 0.9)]
    env.draw_task(axes[0])
    for pick in picks:
        q = np.repeat(states[pick][None], len(grid), 0)
        moved = q.copy()
        for _ in range(5):
            moved = one_step(cvae, grid[:, None], moved, env.dt)
        draw_arms(axes[0], env, states[pick], color="0.5")
        ends = kinematics.end_effector(moved, env.link_length)
        axes[0].scatter(ends[:, 0], ends[:, 1], c=grid, cmap=LATENT_COLORS, s=12, zorder=3)
        progress = task.progress(env, q, one_step(cvae, grid[:, None], q, env.dt))
        axes[1].plot(grid, progress, "-o", ms=3, label=f"x = {coordinate[pick]:.2f}")
    _frame(axes[0], env, "cVAE: effect of z at three states (5 steps; yellow = +1)")
    axes[1].set(xlabel="z", ylabel="distance moved × (+1 if rightwards)", title="cVAE: one step vs z")
    axes[1].legend(fontsize=8)
    start = states[picks[0]]
    for ax, model in zip(axes[2:], ("vae", "cvae"), strict=True):
        env.draw_task(ax)
        _draw_rollout(
            ax,
            env,
            _constant_rollout(_decoder(output_dir, "planar_sine", model, env), start, [1.0], 30, env.dt),
        )
        _frame(ax, env, f"{model.upper()}: z = +1 for 30 steps")
    return fig


def rotate_figure(output_dir: Path, env, states: np.ndarray) -> plt.Figure:
    task = TASKS["planar_rotate"]
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.5))
    cvae = _decoder(output_dir, "planar_rotate", "cvae", env)
    grid = np.linspace(-1, 1, 11)
    order = np.argsort(task.coordinate(env, states))
    for pick in order[np.linspace(0, len(order) - 1, 5).round().astype(int)]:
        q = np.repeat(states[pick][None], len(grid), 0)
        axes[0].plot(
            grid, np.degrees(task.progress(env, q, one_step(cvae, grid[:, None], q, env.dt))), "-o", ms=3
        )
    axes[0].set(
        xlabel="z", ylabel="gripper rotation per step (°)", title="cVAE: box rotation vs z at 5 states"
    )
    start = states[order[len(order) // 2]]
    for ax, model in zip(axes[1:], ("vae", "cvae"), strict=True):
        states_z = _constant_rollout(
            _decoder(output_dir, "planar_rotate", model, env), start, [1.0], 30, env.dt
        )
        env.draw_task(ax, states_z[0], color="lightblue")
        _draw_rollout(ax, env, states_z)
        _frame(ax, env, f"{model.upper()}: z = +1 for 30 steps (box and pivot at start)")
    return fig


def circle_figure(output_dir: Path, env, states: np.ndarray) -> plt.Figure:
    fig, axes = plt.subplots(1, 2, figsize=(10, 5))
    picks = states[np.random.default_rng(0).choice(len(states), 8, replace=False)]
    for ax, model in zip(axes, ("vae", "cvae"), strict=True):
        decoder = _decoder(output_dir, "planar_circle", model, env)
        env.draw_task(ax)
        ends = kinematics.end_effector(picks, env.link_length)
        ax.scatter(ends[:, 0], ends[:, 1], color="k", s=12, zorder=3)
        for axis, color in ((0, "tab:red"), (1, "tab:blue")):
            unit = np.zeros((len(picks), 2))
            unit[:, axis] = 1.0
            moved = picks
            for _ in range(5):
                moved = one_step(decoder, unit, moved, env.dt)
            delta = kinematics.end_effector(moved, env.link_length) - ends
            ax.quiver(
                ends[:, 0],
                ends[:, 1],
                delta[:, 0],
                delta[:, 1],
                color=color,
                angles="xy",
                scale_units="xy",
                scale=0.5,
                width=0.005,
                label=f"z{axis + 1} = +1",
            )
        ax.legend(fontsize=8, loc="lower left")
        _frame(ax, env, f"{model.upper()}: end-effector motion of z₁ and z₂ (5 steps, ×2)")
    return fig


def reach_figure(output_dir: Path, env, steps: int) -> plt.Figure:
    fig, axes = plt.subplots(1, 2, figsize=(10, 5))
    grid = np.linspace(-1, 1, 11)
    for ax, model in zip(axes, ("vae", "cvae"), strict=True):
        paths = reach_rollouts(env, _decoder(output_dir, "planar_reach", model, env), grid, steps)
        env.draw_task(ax)
        for z, path in zip(grid, paths, strict=True):
            ax.plot(path[:, 0], path[:, 1], color=LATENT_COLORS((z + 1) / 2), lw=1.5)
        ax.plot(*paths[0, 0], "ko", ms=6)
        _frame(ax, env, f"{model.upper()}: constant z ∈ [-1, 1] (purple → yellow)")
    return fig


def make_figures(output_dir: Path, tasks: list[str]) -> list[Path]:
    """Write `figure_<task>.png` for each task (from its seed-0 VAE and cVAE); return their paths."""
    written = []
    for task in tasks:
        missing = [m for m in FIGURE_MODELS if not (output_dir / "models" / task / m).is_dir()]
        if missing:
            print(f"No figure for {task}: it compares {FIGURE_MODELS}, but {missing} were not trained.")
            continue
        config = TASKS[task].env_config()
        env = config.make_env().unwrapped
        dataset = LeRobotDataset(f"local/{task}", root=output_dir / "datasets" / task)
        states = load_columns(dataset, [OBS_STATE])[OBS_STATE].double().numpy()
        if task == "planar_sine":
            fig = sine_figure(output_dir, env, states)
        elif task == "planar_rotate":
            fig = rotate_figure(output_dir, env, states)
        elif task == "planar_circle":
            fig = circle_figure(output_dir, env, states)
        else:
            fig = reach_figure(output_dir, env, config.episode_length)
        fig.tight_layout()
        path = output_dir / f"figure_{task}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        written.append(path)
    return written
