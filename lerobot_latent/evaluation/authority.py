"""Goal-ward authority: can the stick still move the watched point toward the goal off the demonstrations?

From a checkpoint and its task alone (no study, no operator model): states are sampled around the
demonstrated ones (Gaussian noise of several scales on the joint entries the task's actions integrate,
`LatentTaskConfig.action_velocity_of`), and sorted into bands of the studies' novelty measure
(`StateCoverage`: 1 is as far as a typical held-out demonstration; its threshold is where a study counts
a state as out of the data), up to and past that threshold. At each state and for each goal of the task,
every stick input of a grid is put through the expert oracle's one-step prediction (the checkpoint's own
processors and policy, then the task's kinematics: `InterfaceOracle.effect`), and the best input's speed
of the operator's watched point toward the goal is kept. The report is the fraction of (state, goal)
pairs whose best goal-ward speed reaches `min_speed` (0.02 task units per second), per band.

Goals: the task's operator view names them (`TaskView.authority_goals`), from its own sub-goals: Feed's
three morsels, Pour's pre-pour pose and pouring tilt, Cook's reach above each object and the places it
is carried to, Grasp's pre-grasp of each style, `--goals` goals drawn by a planar view. Speeds are in
the view's units: metres for points; the robosuite views scale angles by `TILT_SCALE` (0.1 m/rad), so
0.02/s is 2 cm/s of the point or 0.2 rad/s of tilt (docs/relabeling.md). (state, goal) pairs already
within the goal's tolerance are left out.

Example:
    lerobot-latent-authority --policy_path=outputs/eating/models/cvae --env.type=robosuite_feed \\
        --dataset_root=outputs/eating/data/robosuite_feed --output_dir=outputs/authority/cvae
"""

import json
import logging
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
from lerobot.configs import parser
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import OBS_STATE

from lerobot_latent.coverage import StateCoverage
from lerobot_latent.foundations.cli import OutputExistsError, run_cli
from lerobot_latent.foundations.operator_contract import TaskView
from lerobot_latent.operators.oracle import InterfaceOracle
from lerobot_latent.tasks.base import LatentTaskConfig

#: File names of the report in `--output_dir`.
TABLE_FILE, FIGURE_FILE, RESULTS_FILE = "authority.md", "authority.png", "authority.json"


def stick_grid(axes: int, points: int) -> np.ndarray:
    """Every stick input of a `points`-per-axis grid over [-1, 1]^axes, `(points**axes, axes)`."""
    if points < 2:
        raise ValueError(f"--grid must be at least 2 points per axis, got {points}.")
    line = np.linspace(-1.0, 1.0, points)
    return np.stack(np.meshgrid(*[line] * axes, indexing="ij"), axis=-1).reshape(-1, axes)


def goal_ward_speed(motion: np.ndarray, position: np.ndarray, target: np.ndarray, dt: float) -> float:
    """The largest speed toward `target` among one-step motions `(n, k)` of the point at `position`."""
    direction = np.asarray(target, dtype=np.float64) - np.asarray(position, dtype=np.float64)
    return float(np.max(motion @ (direction / np.linalg.norm(direction))) / dt)


def band_edges(threshold: float) -> list[float]:
    """Novelty band edges: 0, 1, 2 (those below the threshold), the threshold, 1.5× and 2× it, ∞."""
    inner = [edge for edge in (1.0, 2.0) if edge < threshold]
    return [0.0, *inner, threshold, 1.5 * threshold, 2.0 * threshold, float("inf")]


def band_label(low: float, high: float, threshold: float) -> str:
    def name(value: float) -> str:
        if value == threshold:
            return "thr"
        if value in (1.5 * threshold, 2.0 * threshold):
            return f"{value / threshold:g}·thr"
        return f"{value:g}"

    return f"[{name(low)}, {name(high)})" if np.isfinite(high) else f"≥ {name(low)}"


def place(env: gym.Env, state: np.ndarray) -> dict:
    """Put the (unwrapped) task env's robot into `state` and return its observation there (robosuite:
    the arm's joints, and the gripper's opening split evenly between its two fingers)."""
    if hasattr(env, "q"):  # planar arms: the state is the joint angles
        env.q = np.asarray(state, dtype=np.float64).copy()
        return env._observation()
    import mujoco

    task = env.task_env
    data = task.sim.data._data
    arm = len(task.arm_qpos_indexes)
    data.qpos[task.arm_qpos_indexes] = state[:arm]
    data.qpos[task.finger_qpos_indexes] = [state[arm] / 2, -state[arm] / 2]
    mujoco.mj_forward(task.sim.model._model, data)
    return env._observation(task._get_observations(force_update=True))


def goal_views(
    env_cfg: LatentTaskConfig, env: gym.Env, info: dict, goals: int, rng: np.random.Generator
) -> dict[str, TaskView]:
    """The task's goals, by name, as its operator view declares them (`TaskView.authority_goals`)."""
    views = env_cfg.make_view().authority_goals(env, info, rng, goals)
    if not views:
        raise ValueError(
            f"--env.type={env_cfg.type} declares no goals for goal-ward authority (its view has no "
            "`authority_goals`); use a task that does (robosuite_feed, pour, cook, grasp or a planar one)."
        )
    return views


@dataclass
class AuthorityResult:
    """Per sampled state: its novelty and, per goal (named in `goals`), the best goal-ward speed (NaN:
    within tolerance)."""

    novelty: np.ndarray
    speeds: np.ndarray
    threshold: float
    edges: list[float]
    min_speed: float
    goals: list[str]

    def bands(self) -> list[dict]:
        """Per band: states, (state, goal) pairs, fraction of pairs with speed ≥ min_speed (overall and
        per goal), and the median best speed."""
        rows = []
        for low, high in zip(self.edges[:-1], self.edges[1:], strict=True):
            inside = (self.novelty >= low) & (self.novelty < high)
            speeds = self.speeds[inside]
            valid = np.isfinite(speeds)
            per_goal = [
                float(np.mean(column[np.isfinite(column)] >= self.min_speed))
                if np.isfinite(column).any()
                else float("nan")
                for column in speeds.T
            ]
            rows.append(
                {
                    "band": band_label(low, high, self.threshold),
                    "low": low,
                    "high": high,
                    "states": int(inside.sum()),
                    "pairs": int(valid.sum()),
                    "fraction": float(np.mean(speeds[valid] >= self.min_speed))
                    if valid.any()
                    else float("nan"),
                    "fraction_per_goal": per_goal,
                    "median_speed": float(np.median(speeds[valid])) if valid.any() else float("nan"),
                }
            )
        return rows

    def markdown(self, unit: str = "m/s") -> str:
        head = (
            f"| novelty band | states | pairs | speed ≥ {self.min_speed:g} {unit} | "
            + " | ".join(self.goals)
            + f" | median best speed ({unit}) |"
        )
        lines = [head, "|" + "---|" * (5 + len(self.goals))]
        for row in self.bands():
            per_goal = " | ".join(
                f"{value:.0%}" if np.isfinite(value) else "–" for value in row["fraction_per_goal"]
            )
            fraction = f"{row['fraction']:.0%}" if np.isfinite(row["fraction"]) else "–"
            lines.append(
                f"| {row['band']} | {row['states']} | {row['pairs']} | {fraction} | {per_goal} | "
                f"{row['median_speed']:.3g} |"
            )
        lines.append(f"\nOut-of-data threshold (novelty): {self.threshold:.3g}.")
        return "\n".join(lines)


def sample_states(
    coverage: StateCoverage,
    states: np.ndarray,
    entries: list[int],
    sigmas: list[float],
    edges: list[float],
    per_band: int,
    rng: np.random.Generator,
    rounds: int = 20,
) -> tuple[np.ndarray, np.ndarray]:
    """Demonstrated states with Gaussian noise of each scale of `sigmas` on `entries`, at most `per_band`
    per novelty band (drawn in rounds until every band is full or `rounds` is spent)."""
    kept, novelty = [], []
    counts = np.zeros(len(edges) - 1, dtype=int)
    for _ in range(rounds):
        picks = states[rng.integers(len(states), size=(len(sigmas), per_band))]
        noise = rng.standard_normal((len(sigmas), per_band, len(entries))) * np.asarray(sigmas)[:, None, None]
        picks[..., entries] += noise
        picks = picks.reshape(-1, states.shape[1])
        values = coverage.novelty(picks)
        band = np.searchsorted(edges, values, side="right") - 1
        for state, value, b in zip(picks, values, band, strict=True):
            if counts[b] < per_band:
                kept.append(state)
                novelty.append(value)
                counts[b] += 1
        if counts.min() >= per_band:
            break
    return np.asarray(kept), np.asarray(novelty)


def measure_authority(
    checkpoint: Path,
    env_cfg: EnvConfig,
    train_states: np.ndarray,
    episode_index: np.ndarray,
    per_band: int = 50,
    grid: int = 9,
    min_speed: float = 0.02,
    sigmas: tuple[float, ...] = (0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.4),
    goals: int = 3,
    layouts: int = 4,
    seed: int = 0,
) -> AuthorityResult:
    """Goal-ward authority of the checkpoint on the task `env_cfg` (module docstring).

    Args:
        checkpoint: The interface's `pretrained_model` folder.
        env_cfg: The task (`--env.type`); its operator is not used.
        train_states: The demonstrated `observation.state` rows the checkpoint was trained on, `(n, d)`.
        episode_index: Episode of each row (for the novelty measure's held-out scale).
        per_band: States per novelty band.
        grid: Stick inputs per axis (the grid spans [-1, 1] on each of `env_cfg.operator_axes` axes).
        min_speed: Goal-ward speed that counts as authority (task units per second).
        sigmas: Noise scales (state units, rad) the states are sampled with.
        goals: Goals to draw where the task draws them at random (planar; Grasp with uniform styles).
        layouts: Env resets (plate positions, goals) the states are spread over.
        seed: Seed of the sampling and of the resets.
    """
    rng = np.random.default_rng(seed)
    coverage = StateCoverage(train_states, episode_index)
    edges = band_edges(coverage.threshold)
    declared = env_cfg.action_velocity_of() if hasattr(env_cfg, "action_velocity_of") else None
    entries = [i for i in (declared or range(train_states.shape[1])) if i is not None]
    states, novelty = sample_states(coverage, train_states, entries, list(sigmas), edges, per_band, rng)
    inputs = stick_grid(env_cfg.operator_axes, grid)
    env = env_cfg.make_env().unwrapped
    speeds, names = None, None
    try:
        chunks = np.array_split(rng.permutation(len(states)), layouts)
        for layout, chunk in enumerate(chunks):
            _, info = env.reset(seed=seed + layout)
            views = goal_views(env_cfg, env, info, goals, rng)
            names = list(views) if names is None else names
            speeds = np.full((len(states), len(views)), np.nan) if speeds is None else speeds
            oracle = InterfaceOracle(checkpoint, env, next(iter(views.values())))
            for row in chunk:
                observation = place(env, states[row])
                motion = oracle.effect(observation, inputs, mode=0)
                for g, view in enumerate(views.values()):
                    seen = view.observe(env, observation, info)
                    if np.linalg.norm(seen.target - seen.position) > seen.tolerance:
                        speeds[row, g] = goal_ward_speed(motion, seen.position, seen.target, env.dt)
    finally:
        env.close()
    return AuthorityResult(novelty, speeds, coverage.threshold, edges, min_speed, names)


def save_figure(result: AuthorityResult, path: Path, title: str) -> None:
    """Bar chart: fraction of (state, goal) pairs with authority, per novelty band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = result.bands()
    fig, ax = plt.subplots(figsize=(6, 3.2))
    ax.bar(range(len(rows)), [row["fraction"] for row in rows], color="tab:blue")
    ax.set_xticks(range(len(rows)), [row["band"] for row in rows], fontsize=8)
    ax.set_ylim(0, 1)
    ax.set_xlabel("novelty band (thr: the studies' out-of-data threshold)")
    ax.set_ylabel(f"states with goal-ward\nspeed ≥ {result.min_speed:g}")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


@dataclass
class AuthorityConfig:
    """`lerobot-latent-authority` configuration.

    Args:
        policy_path: The interface checkpoint (`pretrained_model` folder).
        env: The task (`--env.type=robosuite_feed|pour|cook|grasp`, a planar task); `operator_axes` sets
            the stick.
        dataset_root: The demonstrations the checkpoint was trained on (a local LeRobot dataset).
        output_dir: Folder for authority.md, authority.png and authority.json; must not exist.
        per_band: States per novelty band.
        grid: Stick inputs per axis.
        min_speed: Goal-ward speed that counts (the view's units per second: 0.02 is 2 cm/s on the
            robosuite tasks, or 0.2 rad/s of tilt).
        goals: Goals per layout where the task draws them at random (planar; Grasp's uniform styles).
        layouts: Env resets the states are spread over.
        seed: Seed of the sampling.
    """

    policy_path: Path | None = None
    env: EnvConfig | None = None
    dataset_root: Path | None = None
    output_dir: Path | None = None
    per_band: int = 50
    grid: int = 9
    min_speed: float = 0.02
    goals: int = 3
    layouts: int = 4
    seed: int = 0


@parser.wrap()
def authority_cli(cfg: AuthorityConfig) -> AuthorityResult:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_latent.training.data import check_dataset_root, episode_indices, load_columns

    for name in ("policy_path", "env", "dataset_root", "output_dir"):
        if getattr(cfg, name) is None:
            raise ValueError(f"lerobot-latent-authority needs --{name}{'.type' if name == 'env' else ''}=...")
    if cfg.output_dir.exists():
        raise OutputExistsError(f"--output_dir '{cfg.output_dir}' already exists; choose a new one.")
    repo_id = f"local/{Path(cfg.dataset_root).name}"
    check_dataset_root(repo_id, cfg.dataset_root)  # (LeRobot would look a missing root up on the Hub)
    dataset = LeRobotDataset(repo_id, root=cfg.dataset_root)
    states = load_columns(dataset, [OBS_STATE])[OBS_STATE].double().numpy()
    result = measure_authority(
        cfg.policy_path,
        cfg.env,
        states,
        episode_indices(dataset),
        per_band=cfg.per_band,
        grid=cfg.grid,
        min_speed=cfg.min_speed,
        goals=cfg.goals,
        layouts=cfg.layouts,
        seed=cfg.seed,
    )
    cfg.output_dir.mkdir(parents=True)
    table = result.markdown()
    (cfg.output_dir / TABLE_FILE).write_text(f"# Goal-ward authority of {cfg.policy_path}\n\n{table}\n")
    results = {
        "threshold": result.threshold,
        "min_speed": result.min_speed,
        "goals": result.goals,
        "bands": result.bands(),
    }
    (cfg.output_dir / RESULTS_FILE).write_text(json.dumps(results, indent=2))
    save_figure(result, cfg.output_dir / FIGURE_FILE, f"goal-ward authority: {cfg.policy_path}")
    print(table)
    return result


def main() -> None:
    logging.basicConfig(level=logging.WARNING)
    import lerobot_latent.tasks  # noqa: F401  (registers --env.type)
    import lerobot_policy_latent_action  # noqa: F401  (registers every --policy.type of lerobot-latent)

    run_cli(authority_cli)


if __name__ == "__main__":
    main()
