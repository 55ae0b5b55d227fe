"""The Hub model card of a latent_action checkpoint: it names the task, the embedding and the dataset."""

from __future__ import annotations

from huggingface_hub import ModelCard, ModelCardData

MODEL_NAMES = {"pca": "PCA", "ae": "AE", "vae": "VAE", "cae": "cAE", "cvae": "cVAE"}

TEMPLATE = """---
{{ card_data }}
---

# Latent actions ({{ embedding }}) for {{ task }}

A `latent_action` policy for [LeRobot](https://github.com/huggingface/lerobot), from
[lerobot-latent](https://pypi.org/project/lerobot_policy_latent_action/): a {{ latent_dim }}-DoF latent
action learned with the **{{ embedding }}** embedding of Losey et al., *Controlling Assistive Robots with
Learned Latent Actions* (ICRA 2020). The operator's joystick is the latent `z`
(`{{ latent_key }}`), and the decoder maps it{{ conditioning }} to a {{ action_dim }}-DoF action.

- **Task:** {{ task }}
- **Embedding:** {{ embedding }} (latent dimension {{ latent_dim }})
- **Dataset:** [{{ dataset }}](https://huggingface.co/datasets/{{ dataset }})

## Use

```python
from lerobot_latent import LatentController

controller = LatentController.from_pretrained("{{ repo_id }}")
command = controller.step(z, q)  # joint-velocity command for joystick input z at state q
```
"""


def make_model_card(
    *,
    model: str,
    task: str | None,
    dataset_repo_id: str,
    repo_id: str | None,
    latent_dim: int,
    action_dim: int,
    latent_key: str,
    condition_keys: list[str],
    conditional: bool,
    license: str | None = None,
    tags: list[str] | None = None,
) -> ModelCard:
    """Render the model card of one checkpoint."""
    embedding = MODEL_NAMES[model]
    card_data = ModelCardData(
        license=license or "apache-2.0",
        library_name="lerobot",
        pipeline_tag="robotics",
        tags=sorted(set(tags or []) | {"robotics", "lerobot", "latent_action", "latent-actions", model}),
        model_name=f"latent_action ({embedding})",
        datasets=dataset_repo_id,
    )
    conditioning = f" and the state ({', '.join(condition_keys)})" if conditional else ""
    return ModelCard.from_template(
        card_data,
        template_str=TEMPLATE,
        embedding=embedding,
        task=task or dataset_repo_id,
        dataset=dataset_repo_id,
        repo_id=repo_id or "<repo_id>",
        latent_dim=latent_dim,
        action_dim=action_dim,
        latent_key=latent_key,
        conditioning=conditioning,
    )
