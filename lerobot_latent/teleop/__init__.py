"""Teleoperation: human input devices as LeRobot Teleoperators (`devices`), interactive sessions
(`lerobot-latent-teleop`, `session`) and their live view (`live_view`). The real-time decoder they drive
is `lerobot_latent.runtime.controller.LatentController`."""
