"""Feed: HARMONIC-style assistive eating (study 1 of Losey et al.): the fork above one of three morsels."""

from __future__ import annotations

from typing import Any

import numpy as np
from robosuite.models.objects import BoxObject, CylinderObject, MujocoObject

from robosuite_tasks.assistive_env import AssistiveEnv
from robosuite_tasks.descriptions import VectorLayout
from robosuite_tasks.models import ForkObject

#: The three morsels, and where they lie on the plate (x, y offsets from its center, m).
FOODS = ("carrot", "broccoli", "potato")
MORSEL_LAYOUT = np.array([[-0.03, -0.055], [0.04, 0.0], [-0.03, 0.055]])
MORSEL_COLORS = ((0.95, 0.45, 0.1, 1.0), (0.2, 0.6, 0.2, 1.0), (0.9, 0.8, 0.45, 1.0))
MORSEL_HALF_SIZE = 0.011
PLATE_RADIUS, PLATE_HALF_HEIGHT = 0.1, 0.005


class Feed(AssistiveEnv):
    """The robot holds a fork; a plate carries three morsels; one morsel is the user's hidden goal.

    The plate and the morsels are shifted a little in every episode. The episode counts as a success
    while the fork tip has been held, for `hold_steps` consecutive steps, within `success_radius`
    (horizontally) of the intended morsel and between 0 and `max_hover_height` above its top.

    Args:
        plate_center: Nominal (x, y) of the plate's center on the table, m.
        plate_jitter: Half-width of the uniform per-episode shift of the plate, m.
        morsel_jitter: Half-width of the uniform per-episode shift of each morsel on the plate, m.
        success_radius: Horizontal tolerance of "directly above", m.
        max_hover_height: Highest tip height above the morsel's top that still counts, m.
        hold_steps: Consecutive control steps the tip must stay in the success region.
        reward_shaping: Dense reward `1 - tanh(10 d)` (d: distance to the success region's center)
            instead of the sparse success reward.
        **kwargs: `AssistiveEnv` arguments (control rate, cameras, renderers, seed).
    """

    home_qpos = np.array([0.0, np.pi / 16.0, 0.0, -np.pi / 2.0 - np.pi / 3.0, 0.0, np.pi - 0.2, np.pi / 4])
    goal_names = ("morsel", "morsel_x", "morsel_y", "morsel_z")
    goal_units = ("1", "m", "m", "m")
    goal_description = "the intended morsel: its index in (carrot, broccoli, potato) and its center"
    task_state_feature = VectorLayout.of(
        "world positions of the fork's tine tips and of the centers of the three morsels",
        [f"{part}_{axis}" for part in ("fork_tip", *FOODS) for axis in "xyz"],
        "m",
    )

    def __init__(
        self,
        plate_center: tuple[float, float] = (0.04, 0.0),
        plate_jitter: float = 0.02,
        morsel_jitter: float = 0.012,
        success_radius: float = 0.015,
        max_hover_height: float = 0.05,
        hold_steps: int = 5,
        reward_shaping: bool = False,
        **kwargs: Any,
    ):
        self.plate_center = np.array(plate_center, dtype=np.float64)
        self.plate_jitter = plate_jitter
        self.morsel_jitter = morsel_jitter
        self.success_radius = success_radius
        self.max_hover_height = max_hover_height
        self.hold_steps = hold_steps
        self.reward_shaping = reward_shaping
        self.goal_index = 0
        self.steps_on_goal = 0
        super().__init__(**kwargs)

    # --- model ------------------------------------------------------------------------------------
    def _make_tool(self) -> tuple[MujocoObject, np.ndarray, np.ndarray, float]:
        fork = ForkObject("fork")
        return fork, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), fork.grip_half_width

    def _make_objects(self) -> list[MujocoObject]:
        self.plate = CylinderObject(
            "plate", size=(PLATE_RADIUS, PLATE_HALF_HEIGHT), rgba=(0.96, 0.96, 0.93, 1), joints=None
        )
        self.morsels = [
            BoxObject(food, size=[MORSEL_HALF_SIZE] * 3, rgba=color, joints=None)
            for food, color in zip(FOODS, MORSEL_COLORS, strict=True)
        ]
        return [self.plate, *self.morsels]

    def _setup_references(self) -> None:
        super()._setup_references()
        self.plate_body_id = self.sim.model.body_name2id(self.plate.root_body)
        self.morsel_body_ids = [self.sim.model.body_name2id(m.root_body) for m in self.morsels]
        self.tip_site = f"{self.tool.naming_prefix}tip"

    # --- episode ----------------------------------------------------------------------------------
    def _sample_episode(self) -> None:
        plate_xy = self.plate_center + self.rng.uniform(-self.plate_jitter, self.plate_jitter, size=2)
        plate_top = self.table_height + 2 * PLATE_HALF_HEIGHT
        self.sim.model.body_pos[self.plate_body_id] = [*plate_xy, self.table_height + PLATE_HALF_HEIGHT]
        for body_id, offset in zip(self.morsel_body_ids, MORSEL_LAYOUT, strict=True):
            xy = plate_xy + offset + self.rng.uniform(-self.morsel_jitter, self.morsel_jitter, size=2)
            self.sim.model.body_pos[body_id] = [*xy, plate_top + MORSEL_HALF_SIZE]
        self.goal_index = int(self.rng.integers(len(FOODS)))
        self.steps_on_goal = 0

    def plate_center_top(self) -> np.ndarray:
        """Centre of the plate's top surface."""
        return np.array(self.sim.model.body_pos[self.plate_body_id]) + [0.0, 0.0, PLATE_HALF_HEIGHT]

    def morsel_positions(self) -> np.ndarray:
        """Centers of the three morsels, shape (3, 3)."""
        return np.array(self.sim.model.body_pos[self.morsel_body_ids])

    def goal_point(self) -> np.ndarray:
        """Center of the top face of the intended morsel."""
        return self.morsel_positions()[self.goal_index] + [0.0, 0.0, MORSEL_HALF_SIZE]

    @property
    def tool_tip_site(self) -> str:
        """The fork's tine tips."""
        return self.tip_site

    def tip_position(self) -> np.ndarray:
        """World position of the fork's tine tips."""
        return self.site_pose(self.tip_site)[0]

    @property
    def goal(self) -> np.ndarray:
        return np.array([self.goal_index, *self.morsel_positions()[self.goal_index]], dtype=np.float32)

    @property
    def task_description(self) -> str:
        return f"bring the fork above the {FOODS[self.goal_index]}"

    def task_state(self) -> np.ndarray:
        """Fork tip and the three morsel positions (not which one is the goal)."""
        return np.concatenate([self.tip_position(), self.morsel_positions().ravel()]).astype(np.float32)

    # --- outcome ----------------------------------------------------------------------------------
    def _tip_offset(self) -> np.ndarray:
        """Fork tip relative to the top of the intended morsel."""
        return self.tip_position() - self.goal_point()

    def _tip_on_goal(self) -> bool:
        offset = self._tip_offset()
        return bool(
            np.linalg.norm(offset[:2]) <= self.success_radius and 0.0 <= offset[2] <= self.max_hover_height
        )

    def _post_action(self, action: np.ndarray):
        self.steps_on_goal = self.steps_on_goal + 1 if self._tip_on_goal() else 0
        return super()._post_action(action)

    def _check_success(self) -> bool:
        """The tip has stayed directly above the intended morsel for `hold_steps` steps."""
        return self.steps_on_goal >= self.hold_steps

    def reward(self, action: np.ndarray | None = None) -> float:
        """Sparse: 1 on success. Shaped: `1 - tanh(10 d)` to the middle of the hover region."""
        if self._check_success():
            return 1.0
        if not self.reward_shaping:
            return 0.0
        distance = np.linalg.norm(self._tip_offset() - [0.0, 0.0, self.max_hover_height / 2])
        return float(1.0 - np.tanh(10.0 * distance))

    def task_metrics(self) -> dict[str, Any]:
        offset = self._tip_offset()
        return {"horizontal_error": float(np.linalg.norm(offset[:2])), "height_above_goal": float(offset[2])}
