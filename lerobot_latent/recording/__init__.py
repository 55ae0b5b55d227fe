"""Recording scripted demonstrations into LeRobot datasets (`lerobot-latent-record`)."""
