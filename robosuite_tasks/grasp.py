"""Grasp: grasp an object in a requested style and lift it (the appendix of Losey et al., "dexterous
manipulation"): a water bottle, a drill or a spray bottle, grasped along a continuous spectrum."""

from __future__ import annotations

from typing import Any

import numpy as np
from robosuite.models.objects import MujocoObject

from robosuite_tasks.descriptions import VectorLayout
from robosuite_tasks.grasp_objects import DESIGNS, GraspableObject
from robosuite_tasks.grasping import GRIPPER_OPEN as GRIPPER_OPEN  # re-exported: tests drive the button
from robosuite_tasks.grasping import GraspingEnv


class Grasp(GraspingEnv):
    """An object stands on the table; the user wants it grasped in a hidden style and lifted.

    Unlike Feed and Pour the hand starts empty and open (`GraspingEnv`): the gripper button (the
    action's 8th entry) closes the fingers on the object and the grasp holds by friction alone
    (`GraspingEnv`'s weld assist stays off).

    The hidden style s ∈ [-1, 1] chooses where the object is grasped, continuously along its axis
    (`GraspSpectrum`: the drill from the base through the handle to the bit, the water bottle from side
    grasps low on the body to a top grasp of the cap, the spray bottle from the body to the trigger).
    `info` reports the achieved style, the grasp point's height on the object axis mapped back through the
    spectrum (in [-1, 1]), and its error against the commanded one. The episode is a success while, for
    `hold_time` seconds in a row, both fingers have touched the object, it has been at least `lift_height`
    above where it stood, and the style error has been at most `style_tolerance`.

    Args:
        task_variant: The object: "bottle", "drill" or "spray".
        object_center: Nominal (x, y) of the object on the table, m.
        position_jitter: Half-width of the uniform per-episode shift of the object, m.
        style_range: Range of the hidden style.
        style_levels: 0: the style is drawn uniformly from `style_range`. n > 0: it is one of n evenly
            spaced styles spanning `style_range` (both ends included), the `(seed mod n)`-th for an episode
            reset with a seed (`episode_seed`), so that n consecutive seeds intend every level once (the
            grasp-style study's evenly spaced intended styles); unseeded resets draw a level from `rng`.
        lift_height: Lift of the object needed for success, m.
        hold_time: Time the lifted grasp must last, s.
        style_tolerance: Largest accepted |achieved - commanded| style.
        reward_shaping: Dense reward (minus the grip point's distance to the style's grasp point, plus the
            lift fraction while grasped) instead of the sparse success.
        **kwargs: `AssistiveEnv` arguments (control rate, cameras, renderers, seed).
    """

    #: The hand horizontal, 20 cm above the table and 15 cm to the object's -y side, pointing along +y,
    #: fingers closing along x: from there the hand reaches side grasps (horizontal) and top grasps
    #: (pointing down) within the Panda's joint limits.
    home_qpos = np.array([-0.6205, 1.2493, 0.0994, -1.0795, 1.0838, 1.213, 1.5389])
    goal_names = ("style",)
    goal_units = ("1",)
    goal_description = "the intended grasp style: where along the object's axis it is grasped, in [-1, 1]"
    variants = tuple(sorted(DESIGNS))

    def __init__(
        self,
        task_variant: str = "drill",
        object_center: tuple[float, float] = (0.06, 0.0),
        position_jitter: float = 0.02,
        style_range: tuple[float, float] = (-1.0, 1.0),
        style_levels: int = 0,
        lift_height: float = 0.10,
        hold_time: float = 1.0,
        style_tolerance: float = 0.2,
        reward_shaping: bool = False,
        **kwargs: Any,
    ):
        if task_variant not in DESIGNS:
            raise ValueError(
                f"Unknown Grasp task_variant {task_variant!r}. Valid variants: {list(self.variants)}."
            )
        if not -1.0 <= style_range[0] <= style_range[1] <= 1.0:
            raise ValueError(f"style_range must satisfy -1 <= low <= high <= 1, got {style_range}.")
        if style_levels < 0:
            raise ValueError(
                f"style_levels must be 0 (uniform styles) or a number of levels, got {style_levels}."
            )
        self.task_variant = task_variant
        self.design = DESIGNS[task_variant]
        self.object_center = np.array(object_center, dtype=np.float64)
        self.position_jitter = position_jitter
        self.style_range = style_range
        self.style_levels = style_levels
        self.lift_height = lift_height
        self.hold_time = hold_time
        self.style_tolerance = style_tolerance
        self.reward_shaping = reward_shaping
        self.style = 0.0
        self.start_height = 0.0
        self.steps_held = 0
        super().__init__(grasp_assist=False, **kwargs)
        self.hold_steps = int(round(hold_time * self.control_freq))

    @property
    def task_state_names(self) -> tuple[str, ...]:
        """Names of the `task_state` entries: the object's position and orientation quaternion."""
        return tuple(f"{self.task_variant}_{axis}" for axis in ("x", "y", "z", "qw", "qx", "qy", "qz"))

    @property
    def task_state_feature(self) -> VectorLayout:
        """What `task_state` holds, entry by entry (dataset feature names and units)."""
        return VectorLayout.from_names(
            f"world position and orientation (w, x, y, z quaternion) of the {self.task_variant}",
            self.task_state_names,
            ("m",) * 3 + ("1",) * 4,
        )

    # --- model ------------------------------------------------------------------------------------
    def _make_objects(self) -> list[MujocoObject]:
        self.object = GraspableObject(self.task_variant, self.design)
        return [self.object]

    def _setup_references(self) -> None:
        super()._setup_references()
        self.object_body_id = self.sim.model.body_name2id(self.object.root_body)
        gripper = self.robots[0].gripper["right"]
        self.finger_geoms = [gripper.important_geoms["left_finger"], gripper.important_geoms["right_finger"]]

    # --- episode ----------------------------------------------------------------------------------
    def _sample_episode(self) -> None:
        xy = self.object_center + self.rng.uniform(-self.position_jitter, self.position_jitter, size=2)
        position = [*xy, self.table_height]
        self.sim.data.set_joint_qpos(self.object.joints[0], np.array([*position, 1.0, 0.0, 0.0, 0.0]))
        self.start_height = self.table_height
        if self.style_levels == 0:
            self.style = float(self.rng.uniform(*self.style_range))
        else:
            seed = self.episode_seed
            level = int(self.rng.integers(self.style_levels)) if seed is None else seed % self.style_levels
            self.style = float(np.linspace(*self.style_range, self.style_levels)[level])
        self.steps_held = 0

    # --- state ------------------------------------------------------------------------------------
    def object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World position of the object's origin (bottom center) and its rotation matrix."""
        return self.body_pose(self.object_body_id)

    def grasp_target(self, style: float | None = None) -> tuple[np.ndarray, float]:
        """World grasp point of a style (default: the episode's) on the object axis, and the hand pitch."""
        style = self.style if style is None else style
        position, rotation = self.object_pose()
        height = self.design.spectrum.height(style)
        return position + rotation @ [0.0, 0.0, height], self.design.spectrum.pitch(style)

    def grip_height(self) -> float:
        """Height of the grip point (between the finger pads) along the object's axis, m above its bottom."""
        position, rotation = self.object_pose()
        return float((self.site_pose(self.grip_site)[0] - position) @ rotation[:, 2])

    def achieved_style(self) -> float:
        """The style of the current grip point: its height on the object axis mapped through the spectrum."""
        return self.design.spectrum.style(self.grip_height())

    def is_grasped(self) -> bool:
        """Both fingers touch the object."""
        return bool(self._check_grasp(gripper=self.finger_geoms, object_geoms=self.object))

    def lift(self) -> float:
        """Height of the object's origin above where it stood, m."""
        return float(self.object_pose()[0][2] - self.start_height)

    @property
    def goal(self) -> np.ndarray:
        return np.array([self.style], dtype=np.float32)

    @property
    def task_description(self) -> str:
        return f"grasp the {self.design.label} {self.design.spectrum.region(self.style)} and lift it"

    def task_state(self) -> np.ndarray:
        """The object's position and (w, x, y, z) orientation, as a person sees it (not the style)."""
        position = self.sim.data.body_xpos[self.object_body_id]
        quat = self.sim.data.body_xquat[self.object_body_id]  # MuJoCo's (w, x, y, z)
        return np.concatenate([position, quat]).astype(np.float32)

    # --- outcome ----------------------------------------------------------------------------------
    def _holds_style(self) -> bool:
        return (
            self.is_grasped()
            and self.lift() >= self.lift_height
            and abs(self.achieved_style() - self.style) <= self.style_tolerance
        )

    def _post_action(self, action: np.ndarray):
        self.steps_held = self.steps_held + 1 if self._holds_style() else 0
        return super()._post_action(action)

    def _check_success(self) -> bool:
        """The object has been held, lifted by `lift_height`, in the right style for `hold_time`."""
        return self.steps_held >= self.hold_steps

    def reward(self, action: np.ndarray | None = None) -> float:
        """Sparse: 1 on success. Shaped: minus the grip point's distance to the style's grasp point, plus
        the fraction of the lift made while grasped."""
        if self._check_success():
            return 1.0
        if not self.reward_shaping:
            return 0.0
        distance = np.linalg.norm(self.site_pose(self.grip_site)[0] - self.grasp_target()[0])
        lifted = float(np.clip(self.lift() / self.lift_height, 0.0, 1.0)) if self.is_grasped() else 0.0
        return float(lifted - distance)

    def task_metrics(self) -> dict[str, Any]:
        achieved = self.achieved_style()
        return {
            "achieved_style": achieved,
            "style_error": abs(achieved - self.style),
            "grasped": self.is_grasped(),
            "lift": self.lift(),
        }
