"""Mode-switching end-effector teleoperation as a LeRobot policy (see `EndEffectorConfig`).

    stick z, mode button → ModeSwitcher → twist v (held at zero during a switch's dwell)
    q̇ = J⁺_λ(q) v, scaled into ±max_joint_velocity; the gripper entry holds the gripper button's last press

The policy has no learned weights; its state (each episode's mode, dwell and gripper state) is cleared
by `reset()`.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from huggingface_hub import ModelCard
from lerobot.policies.pretrained import PreTrainedPolicy
from torch import Tensor

from lerobot_latent.foundations.operator_input import BUTTONS, GRIPPER, MODE, latch_gripper
from lerobot_latent.policies.end_effector.arm_models import (
    PANDA_COMPONENTS,
    PLANAR_COMPONENTS,
    ArmModel,
    PandaArmModel,
    PlanarArmModel,
    joint_velocity,
)
from lerobot_latent.policies.end_effector.configuration_end_effector import EndEffectorConfig
from lerobot_latent.policies.end_effector.model_card import make_interface_model_card
from lerobot_latent.policies.end_effector.modes import ModeMap, ModeSwitcher
from lerobot_latent.policies.safe_loading import SafeLoadingPolicy


def to_rows(value: Any, key: str, width: int) -> np.ndarray:
    """A batch entry (tensor, array or list; one row or a batch) as float64 rows of `width` entries."""
    if isinstance(value, Tensor):
        value = value.detach().cpu().numpy()
    array = np.asarray(value, dtype=np.float64)
    if array.ndim == 1:
        array = array[None]
    if array.ndim != 2 or array.shape[1] != width:
        raise ValueError(f"'{key}' must have {width} entries per row, got shape {array.shape}.")
    return array


class RowCache:
    """`function(q)` computed once per distinct `q` (by value): the rows of a batch that share a state (the
    candidate inputs of one probe, `branch`) share its kinematics, exactly as if each computed its own."""

    def __init__(self, function: Callable[[np.ndarray], np.ndarray]):
        self.function = function
        self.values: dict[bytes, np.ndarray] = {}

    def __call__(self, q: np.ndarray) -> np.ndarray:
        key = np.ascontiguousarray(q).tobytes()
        if key not in self.values:
            self.values[key] = self.function(q)
        return self.values[key]


class EndEffectorPolicy(SafeLoadingPolicy, PreTrainedPolicy):
    """Stick → twist of the controlled point (per mode) → joint velocities (damped Jacobian inverse)."""

    config_class = EndEffectorConfig
    name = "end_effector"

    def __init__(self, config: EndEffectorConfig, dataset_stats=None, dataset_meta=None, **kwargs):
        super().__init__(config)
        config.validate_features()
        self.config = config
        self.components = PANDA_COMPONENTS if config.robot == "panda" else PLANAR_COMPONENTS
        self.linear_dim = config.linear_dim
        mode_map = ModeMap.from_names(
            config.modes, self.components, self.linear_dim, config.linear_speed, config.angular_speed
        )
        self.switcher = ModeSwitcher(mode_map, config.dwell_steps)
        self._arm: ArmModel | None = None
        self._gripper_state: np.ndarray | None = None
        #: `joint_action_one`'s joints, action size and gripper flag (read from the config once).
        self._sizes: tuple[int, int, bool] | None = None

    @property
    def arm(self) -> ArmModel:
        """The kinematic model, built on first use (the Panda's loads robosuite's MJCF with MuJoCo)."""
        if self._arm is None:
            if self.config.robot == "panda":
                self._arm = PandaArmModel(np.array(self.config.tool_offset), np.array(self.config.base))
            else:
                self._arm = PlanarArmModel(
                    self.config.n_joints, self.config.link_length, np.array(self.config.base)
                )
        return self._arm

    def generate_model_card(
        self, dataset_repo_id: str, model_type: str, license: str | None, tags: list[str] | None
    ) -> ModelCard:
        """The Hub model card: what the interface does and its settings."""
        return make_interface_model_card(self.config, license=license, tags=tags)

    def get_optim_params(self) -> dict:
        return {}

    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict]:
        raise NotImplementedError(
            f"The {self.name} policy is a fixed teleoperation interface with nothing to train; create its "
            "checkpoint with `lerobot-latent-make-interface` and evaluate it with `lerobot-eval`."
        )

    def reset(self) -> None:
        """Start new episodes: every row back in mode 0 with no dwell and no gripper press."""
        self.switcher.reset()
        self._gripper_state = None

    def branch(self, rows: int, mode: int | None = None) -> EndEffectorPolicy:
        """A copy for probing `rows` candidate inputs from the episode state of row 0 (its mode and dwell,
        see `ModeSwitcher.branch`; in `mode` if given); this policy's state is left unchanged."""
        branch = copy.copy(self)
        branch.switcher = self.switcher.branch(rows, mode)
        return branch

    def read_inputs(self, batch: dict[str, Any]) -> dict[str, np.ndarray]:
        """The stick, the buttons and the joint state of every row, as float64 arrays."""
        config = self.config
        missing = [
            key for key in (config.latent_key, config.buttons_key, config.state_key) if key not in batch
        ]
        if missing:
            raise KeyError(
                f"The {self.name} policy needs {missing} in the batch (the operator's input arrives as "
                f"'{config.latent_key}' and '{config.buttons_key}', or in 'observation.robot_state' through "
                f"the 'operator_input' preprocessor step: evaluate on an env that carries an operator); "
                f"the batch has {sorted(batch)}."
            )
        inputs = {
            "stick": to_rows(batch[config.latent_key], config.latent_key, config.axes),
            "buttons": to_rows(batch[config.buttons_key], config.buttons_key, len(BUTTONS)),
            "state": to_rows(
                batch[config.state_key], config.state_key, config.input_features[config.state_key].shape[0]
            ),
        }
        sizes = {key: len(value) for key, value in inputs.items()}
        if len(set(sizes.values())) != 1:
            raise ValueError(f"The batch entries have different numbers of rows: {sizes}.")
        return inputs

    def command_twist(self, inputs: dict[str, np.ndarray], valid: np.ndarray) -> np.ndarray:
        """The twist of every row, shape `(batch, n_components)`: the operator's, through the modes."""
        return self.switcher.step(inputs["stick"], inputs["buttons"][:, MODE], valid)

    @torch.no_grad()
    def select_action(self, batch: dict[str, Any], **kwargs) -> Tensor:
        """Joint velocities (+ the gripper button) of shape `(batch, action_dim)`, finite and within limits.

        Rows whose stick, buttons or state (or other inputs) are not finite get a zero action and leave
        their mode state untouched.
        """
        inputs = self.read_inputs(batch)
        valid = np.all(
            [np.isfinite(value).reshape(len(value), -1).all(-1) for value in inputs.values()], axis=0
        )
        return torch.as_tensor(self.joint_actions(inputs, valid), dtype=torch.float32)

    def joint_actions(self, inputs: dict[str, np.ndarray], valid: np.ndarray) -> np.ndarray:
        """The actions of `select_action` in float64, from `read_inputs`' arrays: the valid rows advance
        their mode and gripper state, the others get a zero action and keep theirs."""
        twist = self.command_twist(inputs, valid)
        if self._gripper_state is None or len(self._gripper_state) != len(valid):
            self._gripper_state = np.zeros(len(valid))
        self._gripper_state = np.where(
            valid, latch_gripper(inputs["buttons"][:, GRIPPER], self._gripper_state), self._gripper_state
        )
        n_joints = self.config.n_joints
        action = np.zeros((len(valid), self.config.action_dim))
        jacobians = RowCache(self.arm.jacobian)  # a probe's rows share one state
        for row in np.flatnonzero(valid):
            jac = jacobians(inputs["state"][row, :n_joints])
            action[row, :n_joints] = joint_velocity(
                jac, twist[row], self.config.damping, self.config.max_joint_velocity
            )
            if self.config.has_gripper:
                action[row, -1] = self._gripper_state[row]
        action[~np.isfinite(action).all(-1)] = 0.0
        return action

    def joint_action_one(self, stick: np.ndarray, buttons: np.ndarray, state: np.ndarray) -> np.ndarray:
        """`joint_actions` of a batch of one valid row (finite stick `(axes,)`, buttons and state), without
        the batch's overhead: the same action and state updates (a test compares them)."""
        twist = self.switcher.step_one(stick, buttons[MODE])
        if self._gripper_state is None or len(self._gripper_state) != 1:
            self._gripper_state = np.zeros(1)
        button = buttons[GRIPPER]
        if button > 0.5 or button < -0.5:
            self._gripper_state[0] = 1.0 if button > 0.5 else -1.0
        if self._sizes is None:
            config = self.config
            self._sizes = (config.n_joints, config.action_dim, config.has_gripper)
        n_joints, action_dim, has_gripper = self._sizes
        action = np.zeros(action_dim)
        action[:n_joints] = joint_velocity(
            self.arm.jacobian(state[:n_joints]), twist, self.config.damping, self.config.max_joint_velocity
        )
        if has_gripper:
            action[-1] = self._gripper_state[0]
        if not np.isfinite(action.dot(action)):
            action[:] = 0.0
        return action

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Any], **kwargs) -> Tensor:
        """A chunk of one action, `(batch, 1, action_dim)` (advances the mode state like `select_action`)."""
        return self.select_action(batch).unsqueeze(1)
