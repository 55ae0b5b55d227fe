"""`lerobot-latent-demo` (`make demo`): the paper's Sine study end to end, in about two minutes.

Records the Sine task, trains PCA, AE, VAE, cAE and cVAE with the fast trainer, prints the accuracy
table (test MSE as a percentage of PCA's, next to the paper's) and writes `sine_latent_actions.png`:
the cVAE's latent action effect at three states along the wave (the paper's Fig. 3B) and rollouts
under a constant z = +1 for VAE and cVAE (Fig. 3C).
"""

import json
import logging
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import datasets
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from lerobot.configs import parser  # noqa: E402
from lerobot.configs.default import DatasetConfig  # noqa: E402
from lerobot.datasets.lerobot_dataset import LeRobotDataset  # noqa: E402

from lerobot_latent.checkpoints.latent_checkpoint import LatentCheckpoint  # noqa: E402
from lerobot_latent.foundations.cli import run_cli
from lerobot_latent.policies.latent_action import LatentActionConfig  # noqa: E402
from lerobot_latent.policies.latent_action.configuration_latent_action import MODELS  # noqa: E402
from lerobot_latent.policies.latent_action.model_card import MODEL_NAMES  # noqa: E402
from lerobot_latent.recording.record import DatasetRecordConfig, RecordConfig, record_dataset  # noqa: E402
from lerobot_latent.runtime.controller import LatentController  # noqa: E402
from lerobot_latent.tasks.planar import kinematics  # noqa: E402
from lerobot_latent.tasks.planar.configs import PlanarSineEnvConfig  # noqa: E402
from lerobot_latent.tasks.planar.rendering import draw_arms  # noqa: E402
from lerobot_latent.training.train import FastTrainConfig, save_run  # noqa: E402
from lerobot_latent.training.trainer import train_latent_policy  # noqa: E402

#: Sine accuracy reported by the paper (§V-B), test MSE as a percentage of PCA's.
PAPER_RECON_PERCENT = {"pca": 100.0, "ae": 98.0, "vae": 100.0, "cae": 1.37, "cvae": 3.74}
REPO_ID = "local/planar_sine"


@dataclass
class DemoConfig:
    """`lerobot-latent-demo` configuration.

    Args:
        output_dir: Where the dataset, the five checkpoints, `accuracy.json` and the figure go.
            An existing dataset there is reused; models and figures are rewritten.
        env: The Sine task (`--env.posture_spread=...`, ...).
        num_episodes: Episodes to record (100 × 100 steps = the paper's 10,000 pairs).
        steps: Training steps per model (PCA is fitted in closed form).
        seed: Seed of recording and training.
    """

    output_dir: Path = Path("outputs/demo")
    env: PlanarSineEnvConfig = field(default_factory=PlanarSineEnvConfig)
    num_episodes: int = 100
    steps: int = 15_000
    seed: int = 0


def sine_dataset(cfg: DemoConfig) -> LeRobotDataset:
    root = cfg.output_dir / "data" / "planar_sine"
    if (root / "meta" / "info.json").exists():
        print(f"Reusing the Sine dataset in {root}")
    else:
        shutil.rmtree(root, ignore_errors=True)
        dataset_cfg = DatasetRecordConfig(repo_id=REPO_ID, root=str(root), num_episodes=cfg.num_episodes)
        record_dataset(RecordConfig(env=cfg.env, dataset=dataset_cfg, seed=cfg.seed))
    return LeRobotDataset(REPO_ID, root=root)


def controller_of(result) -> LatentController:
    """The real-time controller of a trained model, without a deadband so small z still act."""
    controller = LatentController.from_checkpoint(
        LatentCheckpoint(None, result.policy, result.preprocessor, result.postprocessor)
    )
    controller.deadband = 0.0
    return controller


def rollout(controller: LatentController, q0: np.ndarray, z: float, steps: int, dt: float) -> np.ndarray:
    """Joint positions under a constant latent input: shape `(steps + 1, n_joints)`."""
    qs = [np.asarray(q0, dtype=np.float64)]
    for _ in range(steps):
        qs.append(qs[-1] + controller.step(np.array([z]), qs[-1]) * dt)
    return np.stack(qs)


def plot_sine(results: dict, env, path: Path) -> None:
    """Fig. 3B/3C: cVAE's latent effect at three states, and z = +1 rollouts of VAE and cVAE."""
    wave, dt, horizon = env.wave, env.dt, 10
    rng = np.random.default_rng(1)
    starts = [env.sample_initial_state(rng) for _ in range(200)]
    xs = wave.nearest_x(kinematics.end_effector(np.stack(starts), env.link_length))
    states = [starts[int(np.argmin(np.abs(xs - x)))] for x in (-0.6, 0.0, 0.6)]
    z_grid = np.linspace(-1, 1, 9)
    cvae = controller_of(results["cvae"])

    fig, axes = plt.subplots(1, 3, figsize=(16, 5))
    curve = wave.point(np.linspace(wave.x_min, wave.x_max, 300))
    ax = axes[0]
    ax.plot(curve[:, 0], curve[:, 1], color="0.7", lw=2)
    cmap = plt.get_cmap("coolwarm")
    for q0 in states:
        draw_arms(ax, env, q0, color="0.3", alpha=0.6)
        for z in z_grid:
            ee = kinematics.end_effector(rollout(cvae, q0, z, horizon, dt), env.link_length)
            ax.plot(ee[:, 0], ee[:, 1], color=cmap((z + 1) / 2), lw=2)
    ax.set(title="cVAE: effect of z at three states (blue z<0, red z>0)", aspect="equal")

    ax = axes[1]
    for q0, label in zip(states, ("left", "middle", "right"), strict=True):
        x0 = wave.nearest_x(kinematics.end_effector(q0, env.link_length))
        moved = [
            wave.nearest_x(kinematics.end_effector(rollout(cvae, q0, z, horizon, dt)[-1], env.link_length))
            - x0
            for z in z_grid
        ]
        ax.plot(z_grid, moved, "o-", label=f"{label} state")
    ax.axhline(0, color="0.8", lw=1)
    ax.set(title=f"cVAE: motion along the wave after {horizon} steps", xlabel="z", ylabel="Δx along wave")
    ax.legend()

    ax = axes[2]
    ax.plot(curve[:, 0], curve[:, 1], color="0.7", lw=2)
    for model, color in (("vae", "tab:orange"), ("cvae", "tab:blue")):
        qs = rollout(controller_of(results[model]), states[1], 1.0, 20, dt)
        for q in qs[::5]:
            draw_arms(ax, env, q, color=color, alpha=0.35)
        ee = kinematics.end_effector(qs, env.link_length)
        ax.plot(ee[:, 0], ee[:, 1], color=color, lw=2.5, label=MODEL_NAMES[model])
    ax.set(title="rollout under constant z = +1 (same start)", aspect="equal")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def accuracy_table(results: dict) -> str:
    pca = results["pca"].metrics["test_mse"]
    lines = ["| model | test MSE | % of PCA | paper % of PCA |", "|---|---|---|---|"]
    for model in MODELS:
        mse = results[model].metrics["test_mse"]
        percent = 100 * mse / pca
        lines.append(f"| {MODEL_NAMES[model]} | {mse:.3e} | {percent:.2f}% | {PAPER_RECON_PERCENT[model]}% |")
    return "\n".join(lines)


@parser.wrap()
def demo(cfg: DemoConfig) -> dict:
    torch.set_num_threads(1)
    cfg.output_dir.mkdir(parents=True, exist_ok=True)
    dataset = sine_dataset(cfg)
    models_dir = cfg.output_dir / "models"
    shutil.rmtree(models_dir, ignore_errors=True)
    results = {}
    for model in MODELS:
        policy_cfg = LatentActionConfig(model=model)
        results[model] = train_latent_policy(policy_cfg, dataset, steps=cfg.steps, seed=cfg.seed + 1000)
        run_cfg = FastTrainConfig(
            dataset=DatasetConfig(repo_id=REPO_ID, root=str(dataset.root)), policy=policy_cfg
        )
        save_run(results[model], models_dir / model, run_cfg)
    table = accuracy_table(results)
    print("\nSine accuracy (H1: only state-conditioned models reconstruct accurately)\n" + table)
    summary = {model: result.metrics for model, result in results.items()}
    (cfg.output_dir / "accuracy.json").write_text(json.dumps(summary, indent=2))
    (cfg.output_dir / "accuracy.md").write_text(table + "\n")
    env = cfg.env.make_env().unwrapped
    figure = cfg.output_dir / "sine_latent_actions.png"
    plot_sine(results, env, figure)
    print(f"\nWrote {figure}, {cfg.output_dir / 'accuracy.md'} and checkpoints in {models_dir}/")
    return summary


def main() -> None:
    logging.basicConfig(level=logging.WARNING)
    datasets.disable_progress_bars()
    run_cli(demo)


if __name__ == "__main__":
    main()
