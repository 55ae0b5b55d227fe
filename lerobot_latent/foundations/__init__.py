"""The ground floor: what every room of lerobot-latent may use, importing no other room.

- `task_contract`: what a task provides (its vectors' names and units, its scripted demonstrator).
- `operator_contract`: what an operator sees and does, and what it sees of a task (`TaskView`).
- `operator_input`: how the operator's stick and buttons travel from the env to a policy.
- `processor_allowlist`, `checkpoint_files`: the processor steps a checkpoint may name, and the gate
  every loader passes before LeRobot parses a processor JSON.
- `cli`: the one-line errors and the runner of every `lerobot-latent-*` command.
"""
