"""How far the robot's states are from the demonstrated ones: the paper's §VII limitation, measured."""

from lerobot_latent.coverage.state_coverage import Excursion, StateCoverage

__all__ = ["Excursion", "StateCoverage"]
