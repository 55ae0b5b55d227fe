"""Is the default model joystick-ready? The acceptance measures of zero input, full deflection and
proportionality on the default Sine task (or another task's dataset), on held-out episodes.

    python scripts/joystick_readiness.py [--model cvae] [--root outputs/joystick/planar_sine]
    python scripts/joystick_readiness.py --task robosuite_feed --latent_dim 2 --root DIR

Records the task's default dataset (unless `--root` holds one), trains the model with the fast trainer's
defaults, and prints, on the trainer's held-out test episodes (the last measure for Sine only):
- zero input: ‖φ(0, s)‖ relative to the median demonstrated ‖a‖, over all frames and over the frames
  that move (target ≤ 5%: the moving frames are the measure for tasks whose demonstrations hold still,
  e.g. Feed after its reach), and in task terms the tool speed (m/s: the hand or the tool tip,
  whichever is faster; target ≤ 5% of the median moving demonstrated speed) and the joint speed (rad/s)
  at z = 0;
- the fraction of held-out demonstrations whose input lies within ±1 (target ≥ 99%);
- the tool speed with the stick at 0.1 along each axis, relative to full deflection (10% if proportional);
- at 25 states along the wave, whether the end-effector motion is monotone in z over 21 inputs in
  [−1, 1], the largest step relative to the average step (target ≤ 2), and the slope at zero relative
  to the overall slope.
"""

import argparse
from pathlib import Path

import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_STATE

import lerobot_latent.tasks  # noqa: F401  (registers every --env.type)
from lerobot_latent.evaluation.evaluate import EvalSettings, consistency_states, one_step
from lerobot_latent.evaluation.joystick import (
    proportionality,
    reachable_fraction,
    stick_tool_speed,
    zero_input_measures,
)
from lerobot_latent.evaluation.tasks import TASKS
from lerobot_latent.policies.latent_action import LatentActionConfig
from lerobot_latent.recording.record import DatasetRecordConfig, RecordConfig, record_dataset
from lerobot_latent.runtime.decoder import LatentDecoder
from lerobot_latent.training.data import episode_indices, load_columns, split_by_episode
from lerobot_latent.training.trainer import train_latent_policy


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--model", default="cvae")
    parser.add_argument("--root", default="outputs/joystick/planar_sine")
    parser.add_argument("--seed", type=int, default=1000, help="the trainer's seed (and test split)")
    parser.add_argument("--task", default="planar_sine", help="the --env.type whose dataset to record")
    parser.add_argument("--latent_dim", type=int, default=1)
    parser.add_argument("--zero_input_weight", type=float, default=None, help="default: the config's")
    parser.add_argument(
        "--exact_zero_input", choices=["true", "false"], default=None, help="default: the config's"
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    root = Path(args.root)
    env_cfg = EnvConfig.get_choice_class(args.task)()
    if not root.exists():
        dataset_cfg = DatasetRecordConfig("local/data", str(root))
        record_dataset(RecordConfig(env=env_cfg, dataset=dataset_cfg, num_workers=2))
    dataset = LeRobotDataset("local/data", root=root)
    config = LatentActionConfig(model=args.model, latent_dim=args.latent_dim)
    if args.zero_input_weight is not None:
        config.zero_input_weight = args.zero_input_weight
    if args.exact_zero_input is not None:
        config.exact_zero_input = args.exact_zero_input == "true"
    result = train_latent_policy(config, dataset, seed=args.seed)
    env = env_cfg.make_env().unwrapped
    decoder = LatentDecoder(result.policy, result.preprocessor, result.postprocessor, env.max_joint_velocity)
    _, test = split_by_episode(episode_indices(dataset), 0.1, args.seed)
    columns = {key: value[test] for key, value in load_columns(dataset, [OBS_STATE, ACTION]).items()}
    states = columns[OBS_STATE].double().numpy()
    normalized = result.preprocessor(dict(columns))
    print(f"{args.model} on {args.task}: test MSE {result.metrics['test_mse']:.3e}, {len(states)} held-out")
    zero = zero_input_measures(decoder, env, states, columns[ACTION].double().numpy())
    print(
        f"  zero input: ‖φ(0, s)‖ = {zero['zero_input_ratio']:.2%} of the median demonstrated ‖a‖, "
        f"{zero['zero_input_moving_ratio']:.2%} of the median over the {zero['moving_fraction']:.0%} of "
        "frames that move"
    )
    print(
        f"  zero input in task terms: tool {zero['zero_tool_speed'] * 1e3:.2f} mm/s "
        f"({zero['zero_tool_speed_ratio']:.2%} of the median moving demonstration's "
        f"{zero['moving_tool_speed'] * 1e3:.1f} mm/s), joints {zero['zero_joint_speed']:.4f} rad/s "
        f"(demonstrations: {zero['moving_joint_speed']:.3f} rad/s)"
    )
    reachable = reachable_fraction(result.policy, normalized[OBS_STATE], normalized[ACTION])
    print(f"  held-out demonstrations within ±1: {reachable:.1%}")
    small, full = (stick_tool_speed(decoder, env, states, deflection, env.dt) for deflection in (0.1, 1.0))
    print(
        f"  tool speed with the stick at 0.1 along each axis: {small * 1e3:.1f} mm/s, {small / full:.1%} "
        f"of its {full * 1e3:.1f} mm/s at full deflection (proportional: 10%)"
    )
    if args.task != "planar_sine":
        return
    task = TASKS["planar_sine"]
    picks = consistency_states(task, env, states, EvalSettings())
    shape = proportionality(
        decoder, picks, lambda q, z: task.progress(env, q, one_step(decoder, z, q, env.dt))
    )
    print(
        f"  monotone at {shape['monotone_fraction']:.0%} of {len(picks)} states; largest step "
        f"{shape['max_step_ratio']:.2f}× the average; slope at zero "
        f"{shape['zero_slope_ratio']:.2f}× the overall"
    )


if __name__ == "__main__":
    main()
