"""`lerobot-latent-make-interface`: save a teleoperation-interface policy as a LeRobot checkpoint.

The interfaces (`end_effector`, `shared_autonomy`) have no learned weights, but `lerobot-eval
--policy.path=DIR` needs a checkpoint: the config, the (empty) weights, the processors and a model card.

    lerobot-latent-make-interface --env.type=robosuite_feed --policy.type=shared_autonomy \
        --policy.assistance=high_assist --output_dir=outputs/interfaces/high_assist

The env fixes the observation and action features; the policy's settings are checked against it.
"""

import logging
from dataclasses import dataclass
from pathlib import Path

from lerobot.configs import parser
from lerobot.configs.policies import PreTrainedConfig
from lerobot.configs.types import FeatureType
from lerobot.envs.configs import EnvConfig
from lerobot.envs.utils import env_to_policy_features
from lerobot.policies.factory import get_policy_class, make_pre_post_processors

import lerobot_policy_latent_action  # noqa: F401  (registers the policy and env types)
from lerobot_latent.foundations.cli import run_cli
from lerobot_latent.policies.end_effector import EndEffectorConfig
from lerobot_latent.policies.shared_autonomy import SharedAutonomyConfig


@dataclass
class MakeInterfaceConfig:
    """`lerobot-latent-make-interface` configuration.

    Args:
        env: The task the interface will drive (`--env.type=...`): gives the state, goal and action features.
        policy: The interface, `--policy.type=end_effector|shared_autonomy` and its `--policy.*` settings.
        output_dir: Directory of the checkpoint (LeRobot's `pretrained_model` layout); required.
    """

    env: EnvConfig
    policy: PreTrainedConfig | None = None
    output_dir: Path | None = None


def check_matches_env(policy: EndEffectorConfig, env: EnvConfig) -> None:
    """Raise if the policy's robot, control rate or joint-velocity limit disagree with the env's."""
    planar = getattr(env, "robot_type", "").startswith("planar")
    if planar != (policy.robot == "planar"):
        raise ValueError(
            f"--env.type={env.type} drives a {'planar arm' if planar else 'Panda'}: set "
            f"--policy.robot={'planar' if planar else 'panda'}."
        )
    for name in ("fps", "max_joint_velocity") + (("link_length",) if planar else ()):
        if hasattr(env, name) and getattr(env, name) != getattr(policy, name):
            raise ValueError(
                f"--policy.{name}={getattr(policy, name)} differs from the env's {getattr(env, name)}: "
                f"set --policy.{name}={getattr(env, name)}."
            )


def make_interface(policy: EndEffectorConfig, env: EnvConfig, output_dir: Path | str) -> Path:
    """Build the interface policy for `env`'s features and save it, its processors and a model card."""
    if not isinstance(policy, EndEffectorConfig):
        raise ValueError(
            "lerobot-latent-make-interface saves the fixed interfaces --policy.type=end_effector or "
            f"shared_autonomy, got {policy.type!r}; learned policies are made by lerobot-latent-train."
        )
    check_matches_env(policy, env)
    features = env_to_policy_features(env)
    needed = [policy.state_key] + ([policy.goal_key] if isinstance(policy, SharedAutonomyConfig) else [])
    missing = [key for key in needed if key not in features]
    if missing:
        raise ValueError(
            f"--env.type={env.type} provides {sorted(features)}, not {missing} that the policy reads."
        )
    policy.output_features = {key: ft for key, ft in features.items() if ft.type is FeatureType.ACTION}
    policy.input_features = {key: features[key] for key in needed}
    model = get_policy_class(policy.type)(policy)
    preprocessor, postprocessor = make_pre_post_processors(policy)
    output_dir = Path(output_dir)
    model.save_pretrained(output_dir)
    preprocessor.save_pretrained(output_dir)
    postprocessor.save_pretrained(output_dir)
    model.generate_model_card(str(output_dir), policy.type, None, None).save(output_dir / "README.md")
    return output_dir


@parser.wrap()
def make_interface_cli(cfg: MakeInterfaceConfig) -> None:
    if cfg.policy is None:
        raise ValueError(
            "Choose the interface with --policy.type=end_effector or --policy.type=shared_autonomy."
        )
    if cfg.output_dir is None:
        raise ValueError("Give the checkpoint's directory with --output_dir=DIR.")
    path = make_interface(cfg.policy, cfg.env, cfg.output_dir)
    logging.info(f"Saved the {cfg.policy.type} interface to {path}")
    print(path)


def main() -> None:
    run_cli(make_interface_cli)


if __name__ == "__main__":
    main()
