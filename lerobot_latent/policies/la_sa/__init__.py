"""The `la_sa` policy: learned latent actions with shared autonomy (Jeon, Losey and Sadigh, RSS 2020)."""

from lerobot_latent.policies.la_sa.configuration_la_sa import OBS_BELIEF, LaSaConfig
from lerobot_latent.policies.la_sa.modeling_la_sa import LaSaPolicy
from lerobot_latent.policies.la_sa.processor_la_sa import make_la_sa_pre_post_processors

__all__ = ["OBS_BELIEF", "LaSaConfig", "LaSaPolicy", "make_la_sa_pre_post_processors"]
