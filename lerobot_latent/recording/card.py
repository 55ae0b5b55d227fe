"""The dataset card (`README.md`) of a recorded dataset: what was recorded, and what every feature holds."""

from __future__ import annotations

from pathlib import Path

from huggingface_hub import DatasetCard
from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata
from lerobot.datasets.utils import create_lerobot_dataset_card

PAPER = "https://arxiv.org/abs/1909.09674"
CITATION = """@inproceedings{losey2020controlling,
  title={Controlling Assistive Robots with Learned Latent Actions},
  author={Losey, Dylan P. and Srinivasan, Krishnan and Mandlekar, Ajay and Garg, Animesh and Sadigh, Dorsa},
  booktitle={IEEE International Conference on Robotics and Automation (ICRA)},
  year={2020}
}"""
#: The one command that lets LeRobot's default video decoder (torchcodec) load the videos (README).
FFMPEG_COMMAND = "sudo apt-get install -y ffmpeg"
#: What each recorded vector feature is, in general (its entries are in the table).
ROLES = {
    "observation.state": "the robot's state, the policy's input",
    "observation.environment_state": "object and goal context a user could see, also a policy input",
    "action": "the demonstrated command",
    "goal": "the hidden goal of the frame's step, never a policy input (the task string says it in words)",
}


def feature_table(info: dict) -> str:
    """What every vector feature is (a list), then a Markdown table of their entries: name and unit."""
    vectors = {key: feature for key, feature in info["features"].items() if "units" in feature}
    items = [
        f"- `{key}` ({len(feature['names'])}): {feature.get('description', '')}; "
        f"{ROLES.get(key, 'recorded with every frame')}."
        for key, feature in vectors.items()
    ]
    rows = [
        f"| `{key}` | {i} | `{name}` | {unit} |"
        for key, feature in vectors.items()
        for i, (name, unit) in enumerate(zip(feature["names"], feature["units"], strict=True))
    ]
    return "\n".join([*items, "", "| feature | index | name | unit |", "|---|---|---|---|", *rows])


def scripted_origin(env_type: str) -> str:
    """The card's first sentence for a recording of a task's scripted demonstrator."""
    return (
        f"Scripted demonstrations of the `{env_type}` task of lerobot-latent (a LeRobot policy plugin), "
        "recorded with `lerobot-latent-record` for learning latent actions (Losey et al., ICRA 2020)."
    )


def dataset_description(meta: LeRobotDatasetMetadata, env_type: str, origin: str | None = None) -> str:
    """The card's description: what was recorded, by whom (`origin`, by default the scripted
    demonstrator's), and what every feature holds, with units."""
    info = meta.info
    text = (
        f"{origin or scripted_origin(env_type)}\n\n"
        f"- {info['total_episodes']} successful episodes, {info['total_frames']} frames at {info['fps']} Hz "
        f"({info['total_frames'] / info['fps']:.0f} s of demonstration), robot `{meta.robot_type}`.\n"
        "- Every frame stores the task string and the `goal` of its own step: a demonstrator that changes "
        "direction within an episode (Sine, Rotate, Circle reverse at the ends of their range) labels each "
        "segment by what it does.\n"
        "- Lengths of the planar tasks are in the units of the arm's links (1 per link by default); "
        "robosuite positions are in metres in robosuite's world frame. Unit `1` is a pure number, an "
        "index or a ±1 code.\n\n"
        "### Features\n\n" + feature_table(info) + "\n"
    )
    if meta.video_keys:
        text += (
            f"\nVideos ({', '.join(f'`{key}`' for key in meta.video_keys)}) are AV1 MP4 files. LeRobot "
            "decodes them with torchcodec by default, which needs FFmpeg's libraries "
            f'(`{FFMPEG_COMMAND}`); without them, pass `video_backend="pyav"` to `LeRobotDataset`.\n'
        )
    return text


def dataset_card(meta: LeRobotDatasetMetadata, env_type: str, origin: str | None = None) -> DatasetCard:
    """LeRobot's dataset card with our description (`dataset_description`), the paper and its citation."""
    return create_lerobot_dataset_card(
        tags=["lerobot-latent", env_type],
        dataset_info=meta.info,
        license="apache-2.0",
        repo_id=meta.repo_id,
        dataset_description=dataset_description(meta, env_type, origin),
        paper=PAPER,
        citation_bibtex=CITATION,
    )


def write_card(meta: LeRobotDatasetMetadata, env_type: str, origin: str | None = None) -> Path:
    """Write the dataset card into the local root (`README.md`), so that a folder shared by any means
    describes itself; `origin` says what was recorded (`dataset_description`)."""
    path = Path(meta.root) / "README.md"
    dataset_card(meta, env_type, origin).save(path)
    return path
