"""Teleoperation: the real-time joystick → joint-velocity path."""

from lerobot_latent.teleop.controller import LatentController

__all__ = ["LatentController"]
