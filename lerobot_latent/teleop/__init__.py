"""Teleoperation: the real-time joystick → joint-velocity path (`LatentController`), human input devices
(`devices`) and interactive sessions (`lerobot-latent-teleop`, `teleop`)."""

from lerobot_latent.runtime.controller import LatentController

__all__ = ["LatentController"]
