"""Pushing a recorded dataset, with its dataset card, to the Hugging Face Hub."""

from __future__ import annotations

from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.envs.configs import EnvConfig

PAPER = "https://arxiv.org/abs/1909.09674"
CITATION = """@inproceedings{losey2020controlling,
  title={Controlling Assistive Robots with Learned Latent Actions},
  author={Losey, Dylan P. and Srinivasan, Krishnan and Mandlekar, Ajay and Garg, Animesh and Sadigh, Dorsa},
  booktitle={IEEE International Conference on Robotics and Automation (ICRA)},
  year={2020}
}"""


def dataset_description(dataset: LeRobotDataset, env_cfg: EnvConfig) -> str:
    """The card's description: what was recorded, by whom, and what every feature holds."""
    return (
        f"Scripted demonstrations of the `{env_cfg.type}` task of lerobot-latent, recorded with "
        f"`lerobot-latent-record` for learning latent actions (Losey et al., ICRA 2020).\n\n"
        f"- {dataset.num_episodes} successful episodes, {dataset.num_frames} frames at {dataset.fps} Hz "
        f"({dataset.num_frames / dataset.fps:.0f} s of demonstration), robot `{dataset.meta.robot_type}`.\n"
        "- `observation.state`: joint positions; `action`: joint velocities (plus the gripper button for "
        "robot arms); `observation.environment_state`: object and goal context when the task has one.\n"
        "- `goal`: the episode's hidden goal or style parameters (never part of the policy's input); the "
        "task string says the goal in words."
    )


def push_dataset(dataset: LeRobotDataset, env_cfg: EnvConfig, private: bool) -> None:
    """Push to the Hub with a dataset card; on failure the local dataset stays and the message says how
    to retry."""
    try:
        dataset.push_to_hub(
            private=private,
            tags=["lerobot-latent", env_cfg.type],
            dataset_description=dataset_description(dataset, env_cfg),
            paper=PAPER,
            citation_bibtex=CITATION,
        )
    except Exception as error:  # network, auth or Hub errors all leave the local copy intact
        print(
            f"Could not push {dataset.repo_id} to the Hub ({type(error).__name__}: {error}). "
            f"The dataset is saved in {dataset.root}; push it later with:\n"
            f'  python -c "from lerobot.datasets.lerobot_dataset import LeRobotDataset; '
            f"LeRobotDataset('{dataset.repo_id}', root='{dataset.root}').push_to_hub()\""
        )
