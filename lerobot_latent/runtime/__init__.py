"""The decoder at run time, as a function of stick and state: `LatentController` (the NumPy real-time
path) and the evaluation's decoders (`decoder`)."""
