"""How the simulated operators behave on known linear interfaces (no robot, no learned model).

For each β (fixed for everyone) and for the sampled population, drives three interfaces — a 2-axis
stick whose axes are rotated and scaled relative to the task, the same stick with an effect that turns
as the point moves (state-dependent), and a 2-mode stick (x-y, then z) — from the origin to random
goals at 10 Hz, and prints, for the learning operator (`rational`) and the `expert`
control: the done rate within tolerance, completion time, path length over the straight-line distance,
mode switches per episode, and the first vs the last episode of each participant (learning). Also the
cost of one `act` call. With `--plot=PATH`, a PNG of the distance to the goal over time in the
first and last episodes of a few participants, learner against expert, on each interface.

    python scripts/operator_linear.py [--participants=10] [--episodes=5] [--plot=outputs/operators.png]
"""

import argparse
import time

import numpy as np

from lerobot_latent.foundations.operator_input import MODE
from lerobot_latent.operators import ExpertOperatorConfig, RationalOperatorConfig
from lerobot_latent.operators.linear import LinearInterface, run_episode

STEP_S, TOL, SPEED, MAX_STEPS = 0.1, 0.02, 0.02, 400
ANGLE = 2.0
INTERFACES = {
    "2-axis": LinearInterface(
        [
            SPEED
            * np.array([[np.cos(ANGLE), -np.sin(ANGLE)], [np.sin(ANGLE), np.cos(ANGLE)]])
            @ np.diag([1, 0.6])
        ]
    ),
    "state-dependent": LinearInterface([SPEED * np.eye(2)], twist=4.0),
    "2-mode": LinearInterface(
        [
            SPEED * np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]),
            SPEED * np.array([[0.0, 0.0]] * 2 + [[0.0, 1.0]]),
        ]
    ),
}


def goals(name: str, rng: np.random.Generator) -> np.ndarray:
    if name == "2-mode":
        return np.concatenate([rng.uniform(-0.3, 0.3, 2), rng.choice([-1.0, 1.0], 1) * rng.uniform(0.1, 0.3)])
    return rng.uniform(-0.3, 0.3, 2)


def study(cfg, name: str, participants: int, episodes: int) -> dict[str, float]:
    interface, rows = INTERFACES[name], []
    for seed in range(participants):
        operator = cfg.make(interface.axes, interface.num_modes, seed, step_s=STEP_S)
        rng = np.random.default_rng(1000 + seed)
        for e in range(episodes):
            goal = goals(name, rng)
            start = np.zeros_like(goal)
            ep = run_episode(
                operator,
                interface,
                start,
                goal,
                TOL,
                MAX_STEPS,
                np.random.default_rng([seed, e]),
                oracle=isinstance(cfg, ExpertOperatorConfig),
            )
            ok = ep.done_step is not None and ep.final_error <= TOL
            steps = len(ep.latents)
            rows.append(
                (e, ok, steps * STEP_S, ep.path_length / np.linalg.norm(goal), ep.buttons[:, MODE].sum())
            )
    rows = np.array(rows, dtype=float)
    first, last = rows[rows[:, 0] == 0], rows[rows[:, 0] == episodes - 1]
    return {
        "success": rows[:, 1].mean(),
        "time_s": rows[:, 2].mean(),
        "path_ratio": rows[:, 3].mean(),
        "switches": rows[:, 4].mean(),
        "time_first_s": first[:, 2].mean(),
        "time_last_s": last[:, 2].mean(),
    }


def plot(path: str, episodes: int, participants: int = 4) -> None:
    """Distance to the goal over time, first and last episode of each participant, learner vs expert."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(INTERFACES), figsize=(4.5 * len(INTERFACES), 3.4), sharey=True)
    styles = {("rational", 0): ("tab:orange", ":"), ("rational", episodes - 1): ("tab:orange", "-")}
    styles[("expert", 0)] = ("tab:blue", "-")
    for ax, (name, interface) in zip(axes, INTERFACES.items(), strict=True):
        for cls in (RationalOperatorConfig, ExpertOperatorConfig):
            cfg = cls()
            for seed in range(participants):
                operator = cfg.make(interface.axes, interface.num_modes, seed, step_s=STEP_S)
                rng = np.random.default_rng(1000 + seed)
                for e in range(episodes):
                    goal = goals(name, rng)
                    ep = run_episode(
                        operator,
                        interface,
                        np.zeros_like(goal),
                        goal,
                        TOL,
                        MAX_STEPS,
                        np.random.default_rng([seed, e]),
                        oracle=cls is ExpertOperatorConfig,
                    )
                    if (cfg.type, e) in styles:
                        color, line = styles[(cfg.type, e)]
                        label = f"{cfg.type}, episode {e + 1}" if seed == 0 else None
                        distance = np.linalg.norm(ep.positions - goal, axis=1)
                        ax.plot(np.arange(len(distance)) * STEP_S, distance, line, color=color, label=label)
        ax.axhline(TOL, color="gray", lw=0.8)
        ax.set_title(name)
        ax.set_xlabel("time (s)")
    axes[0].set_ylabel("distance to goal (m)")
    axes[0].legend(fontsize=8)
    fig.suptitle(
        f"Simulated participants on known linear interfaces (default population, {participants} each)"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


def act_cost_us(calls: int = 2000) -> float:
    operator = RationalOperatorConfig().make(2, 1, 0, step_s=STEP_S)
    interface = INTERFACES["2-axis"]
    start = time.perf_counter()
    done = 0
    while done < calls:
        ep = run_episode(
            operator, interface, np.zeros(2), np.array([0.2, 0.1]), TOL, 200, np.random.default_rng(done)
        )
        done += len(ep.latents)
    return (time.perf_counter() - start) / done * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--participants", type=int, default=10)
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--plot", default=None, help="write a PNG of distance-to-goal curves here")
    args = parser.parse_args()
    if args.plot:
        plot(args.plot, args.episodes)
    default = RationalOperatorConfig()
    betas = [(b, b) for b in (1.0, 3.0, 10.0, 30.0)] + [default.beta]
    print(
        f"{args.participants} participants x {args.episodes} episodes, {1 / STEP_S:.0f} Hz, tolerance {TOL} m"
    )
    print("| interface | operator | beta | success | time (s) | first -> last (s) | path ratio | switches |")
    print("|---|---|---|---|---|---|---|---|")
    for name in INTERFACES:
        for beta in betas:
            label = f"{beta[0]:g}" if beta[0] == beta[1] else f"{beta[0]:g}-{beta[1]:g} (population)"
            for cls in (RationalOperatorConfig, ExpertOperatorConfig):
                r = study(cls(beta=beta), name, args.participants, args.episodes)
                print(
                    f"| {name} | {cls().type} | {label} | {r['success']:.2f} | {r['time_s']:.1f} | "
                    f"{r['time_first_s']:.1f} -> {r['time_last_s']:.1f} | {r['path_ratio']:.2f} | "
                    f"{r['switches']:.1f} |"
                )
    print(
        f"\none act() call (rational, 2-axis, 49 candidates, with the episode loop): {act_cost_us():.0f} us"
    )


if __name__ == "__main__":
    main()
