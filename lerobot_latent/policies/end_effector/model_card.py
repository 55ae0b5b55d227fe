"""The Hub model card of an interface checkpoint (`end_effector`, `shared_autonomy`)."""

from __future__ import annotations

from dataclasses import asdict

from huggingface_hub import ModelCard, ModelCardData
from lerobot.configs.policies import PreTrainedConfig

DESCRIPTIONS = {
    "end_effector": (
        "End-effector teleoperation with mode switching, the baseline of Losey et al. (ICRA 2020) and what "
        "today's assistive arms use: the stick drives a Cartesian twist of the controlled point, a button "
        "cycles the modes, and a damped pseudo-inverse of the arm's Jacobian turns the twist into joint "
        "velocities."
    ),
    "shared_autonomy": (
        "Shared autonomy by policy blending (Dragan & Srinivasa 2013; Javdani et al. 2018): a Bayesian "
        "belief over the task's discrete goals, updated from the operator's end-effector input, and a "
        "command that blends the operator's twist with an assistive twist towards the believed goal."
    ),
}
SETTINGS = (
    "robot", "modes", "linear_speed", "angular_speed", "switch_dwell_s", "fps", "tool_offset",
    "assistance", "assist_target", "belief_rationality", "hover_offset",
)  # fmt: skip

TEMPLATE = """---
{{ card_data }}
---

# `{{ policy_type }}` teleoperation interface

A `{{ policy_type }}` policy for [LeRobot](https://github.com/huggingface/lerobot), from lerobot-latent (a
reproduction of Losey et al., *Controlling Assistive Robots with Learned Latent Actions*, ICRA 2020).
{{ description }}

It has no learned weights: it reads the operator's joystick input (`observation.latent`, the buttons in
`observation.buttons`) and the joint positions (`observation.state`), and outputs joint velocities.

## Settings

{{ settings }}

## Use

```bash
lerobot-eval --policy.path=<this checkpoint> --env.type=robosuite_feed --eval.n_episodes=10
```
"""


def make_interface_model_card(
    config: PreTrainedConfig, license: str | None = None, tags: list[str] | None = None
) -> ModelCard:
    """Render the model card of one interface checkpoint."""
    values = asdict(config)
    settings = "\n".join(f"- `{name}`: `{values[name]}`" for name in SETTINGS if name in values)
    card_data = ModelCardData(
        license=license or "apache-2.0",
        library_name="lerobot",
        pipeline_tag="robotics",
        tags=sorted(set(tags or []) | {"robotics", "lerobot", "teleoperation", config.type}),
        model_name=config.type,
    )
    return ModelCard.from_template(
        card_data,
        template_str=TEMPLATE,
        policy_type=config.type,
        description=DESCRIPTIONS[config.type],
        settings=settings,
    )
