"""Success rate of a task's scripted demonstrator from perturbed starts and under DART noise.

Runs the demonstrator as `lerobot-latent-record` does (same reset seeds, same noise), without writing a
dataset, and prints the successes and the mean distance of the start from the unperturbed one:

    python scripts/demonstration_coverage.py --env.type=robosuite_feed --env.start_noise=0.05 \
        --dart_noise=0.1 --episodes=20 --seed=1000
"""

import time
from dataclasses import dataclass, field

from lerobot.configs import parser
from lerobot.envs.configs import EnvConfig

import lerobot_latent.tasks  # noqa: F401  (registers every --env.type of lerobot-latent)
from lerobot_latent.recording.episodes import DartNoise, episode_frames
from lerobot_latent.tasks.base import LatentTaskConfig


@dataclass
class CoverageConfig:
    """Args:
    env: The task, with its `--env.start_noise`.
    dart_noise: `--dataset.dart_noise` of the recorder.
    episodes: Episodes to roll out.
    seed: Reset seed of the first episode (then seed + 1, ...).
    """

    env: EnvConfig = field(default_factory=lambda: EnvConfig.get_choice_class("planar_sine")())
    dart_noise: float = 0.0
    episodes: int = 20
    seed: int = 1000


@parser.wrap()
def main(cfg: CoverageConfig) -> None:
    if not isinstance(cfg.env, LatentTaskConfig):
        raise ValueError(f"--env.type={cfg.env.type} has no scripted demonstrator.")
    dart = DartNoise.of(cfg.env, cfg.dart_noise)
    env, demonstrator = cfg.env.make_env(), cfg.env.make_demonstrator()
    successes, start = [], time.time()
    seeds = range(cfg.seed, cfg.seed + cfg.episodes)
    for seed in seeds:
        info = [info for _, info in episode_frames(env, demonstrator, seed, dart=dart)][-1]
        successes.append(bool(info.get("is_success", False)))
    env.close()
    failed = [seed for seed, success in zip(seeds, successes, strict=True) if not success]
    print(
        f"{cfg.env.type} start_noise={cfg.env.start_noise} dart_noise={cfg.dart_noise}: "
        f"{sum(successes)}/{len(successes)} successes (seeds {cfg.seed}..{cfg.seed + cfg.episodes - 1}, "
        f"{time.time() - start:.0f} s); failed seeds {failed}"
    )


if __name__ == "__main__":
    main()
