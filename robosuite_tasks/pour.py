"""Pour: pour a requested fraction of a cup of balls (the liquid proxy) into a bowl on the table."""

from __future__ import annotations

from typing import Any

import numpy as np
from robosuite.models.objects import BallObject, MujocoObject

from robosuite_tasks.assistive_env import AssistiveEnv
from robosuite_tasks.descriptions import VectorLayout
from robosuite_tasks.models import BALL_BITS, VESSEL_BITS, VesselObject, set_collision_bits, set_condim

CUP_INNER_RADIUS, CUP_HEIGHT, CUP_HANDLE_GAP, CUP_HANDLE_HEIGHT = 0.025, 0.065, 0.025, 0.035
BOWL_INNER_RADIUS, BOWL_HEIGHT = 0.075, 0.05
CUP_FLARE = np.radians(35)  # the cup widens to its rim, so balls slide out well before it is horizontal
CUP_BOTTOM = 0.004  # thickness of the cup's bottom (VesselObject's default wall)
BALL_SPACING = 1.05  # gap factor between the balls' initial lattice sites
SETTLE_TIME = 0.3  # s of simulation that lets the initial stack of balls settle
SLIDE_AXES = (("x", "1 0 0"), ("y", "0 1 0"), ("z", "0 0 1"))
#: Fractions that have a name in task strings ("pour half of the cup into the bowl").
FRACTION_WORDS = {
    1 / 4: "a quarter",
    1 / 3: "a third",
    1 / 2: "half",
    2 / 3: "two thirds",
    3 / 4: "three quarters",
}


def fraction_words(fraction: float) -> str:
    """The named fraction nearest to `fraction`, e.g. 0.48 -> "about half"."""
    nearest = min(FRACTION_WORDS, key=lambda value: abs(value - fraction))
    return FRACTION_WORDS[nearest] if abs(nearest - fraction) < 0.02 else f"about {FRACTION_WORDS[nearest]}"


class Pour(AssistiveEnv):
    """The robot holds a mug of balls by its handle; a bowl stands somewhere on the table.

    The cup hangs in front of the hand and pours over its front rim (the `lip` site).

    The hidden goal is continuous: where the bowl stands (x, y) and which fraction of the balls to pour
    into it. A ball counts as *in the cup* while its center is inside the cup, as *poured*
    once it is inside the bowl, and as *spilled* otherwise (falling balls included). The episode is a
    success while the poured fraction is within `pour_tolerance` of the requested one and the spilled
    fraction is at most `spill_tolerance`; `info` reports both fractions and the error.

    Args:
        num_balls: Balls in the cup at the start (at least 20; they start stacked in rings).
        ball_radius: Mean radius of the balls, m.
        ball_size_spread: Relative spread of the radii: they range evenly over
            `ball_radius · (1 ± ball_size_spread)`.
        fraction_range: Range of the requested fraction.
        target_x_range: Range of the bowl's x on the table, m.
        target_y_range: Range of the bowl's y on the table, m.
        pour_tolerance: Largest accepted |poured - requested| fraction.
        spill_tolerance: Largest accepted spilled fraction.
        reward_shaping: Dense reward `-(|poured - requested| + spilled)` instead of the sparse success.
        **kwargs: `AssistiveEnv` arguments (control rate, cameras, renderers, seed).
    """

    #: The hand points down, the fingers along the world y axis; the cup hangs in front of the hand.
    home_qpos = np.array([0.1748, 0.1196, 0.1037, -2.6403, -0.0331, 2.759, 1.0944])
    goal_names = ("target_x", "target_y", "fraction")
    goal_units = ("m", "m", "1")
    goal_description = "where the bowl stands (x, y) and the fraction of the balls to pour into it"
    task_state_feature = VectorLayout.of(
        "world positions of the bowl (bottom center) and of the cup (bottom center)",
        [f"{part}_{axis}" for part in ("bowl", "cup") for axis in "xyz"],
        "m",
    ) + VectorLayout.of(
        "the fractions of the balls in the cup and in the bowl", ["cup_fraction", "bowl_fraction"], "1"
    )

    def __init__(
        self,
        num_balls: int = 40,
        ball_radius: float = 0.006,
        ball_size_spread: float = 0.1,
        fraction_range: tuple[float, float] = (0.25, 0.75),
        target_x_range: tuple[float, float] = (-0.12, 0.0),
        target_y_range: tuple[float, float] = (-0.2, 0.1),
        pour_tolerance: float = 0.1,
        spill_tolerance: float = 0.1,
        reward_shaping: bool = False,
        **kwargs: Any,
    ):
        if num_balls < 20:
            raise ValueError(f"num_balls must be at least 20 (the liquid proxy), got {num_balls}.")
        if not (ball_radius > 0 and 0 <= ball_size_spread < 1):
            raise ValueError(
                f"ball_radius must be positive and ball_size_spread in [0, 1), got {ball_radius} and "
                f"{ball_size_spread}."
            )
        if not 0 < fraction_range[0] <= fraction_range[1] < 1:
            raise ValueError(f"fraction_range must satisfy 0 < low <= high < 1, got {fraction_range}.")
        self.num_balls = num_balls
        # Evenly spread sizes in a fixed shuffled order: neighbours differ, so the pile never packs into
        # a regular lattice whose layers would slide out all at once.
        spread = np.linspace(1 - ball_size_spread, 1 + ball_size_spread, num_balls)
        self.ball_radii = ball_radius * spread[np.random.default_rng(0).permutation(num_balls)]
        self.balls_per_layer, self.ring_radius, self.layer_height = self.lattice(self.ball_radii.max())
        layers = int(np.ceil(num_balls / self.balls_per_layer))
        if CUP_BOTTOM + 2 * self.ball_radii.max() + (layers - 1) * self.layer_height > CUP_HEIGHT:
            raise ValueError(
                f"{num_balls} balls of radius up to {self.ball_radii.max():.4f} m do not fit the cup "
                f"(inner radius {CUP_INNER_RADIUS} m, height {CUP_HEIGHT} m); use fewer or smaller balls."
            )
        self.fraction_range = fraction_range
        self.target_x_range = target_x_range
        self.target_y_range = target_y_range
        self.pour_tolerance = pour_tolerance
        self.spill_tolerance = spill_tolerance
        self.reward_shaping = reward_shaping
        self.fraction = float(np.mean(fraction_range))
        super().__init__(**kwargs)

    # --- model ------------------------------------------------------------------------------------
    def _make_tool(self) -> tuple[MujocoObject, np.ndarray, np.ndarray, float]:
        """A mug held by its handle: cup +z along the hand's -z, cup +x (the lip) along the hand's +y."""
        self.cup = VesselObject(
            "cup",
            CUP_INNER_RADIUS,
            CUP_HEIGHT,
            rgba=(0.75, 0.85, 0.95, 0.45),
            handle_gap=CUP_HANDLE_GAP,
            handle_height=CUP_HANDLE_HEIGHT,
            flare=CUP_FLARE,
        )
        set_collision_bits(self.cup, VESSEL_BITS, VESSEL_BITS)
        set_condim(self.cup, 1)
        position = np.array([0.0, self.cup.outer_radius + CUP_HANDLE_GAP, CUP_HANDLE_HEIGHT])
        quat = np.array([0.0, np.sqrt(0.5), np.sqrt(0.5), 0.0])  # half-turn about (1, 1, 0)/√2
        return self.cup, position, quat, 0.006

    def _make_objects(self) -> list[MujocoObject]:
        self.bowl = VesselObject(
            "bowl", BOWL_INNER_RADIUS, BOWL_HEIGHT, wall=0.005, n_walls=24, rgba=(0.8, 0.3, 0.2, 1)
        )
        set_condim(self.bowl, 1)
        # Frictionless contacts (condim 1) make the balls flow like a liquid; without friction their spin
        # never matters, so three slide joints per ball replace the free joint (half the DoFs to solve).
        self.balls = [
            BallObject(
                f"ball{i}",
                size=[radius],
                rgba=(0.15, 0.45, 0.95, 1),
                density=1000.0,
                joints=[{"name": axis, "type": "slide", "axis": direction} for axis, direction in SLIDE_AXES],
            )
            for i, radius in enumerate(self.ball_radii)
        ]
        for ball in self.balls:
            set_collision_bits(ball, BALL_BITS, BALL_BITS)
            set_condim(ball, 1)
        return [self.bowl, *self.balls]

    def _setup_references(self) -> None:
        super()._setup_references()
        self.cup_body_id = self.sim.model.body_name2id(self.cup.root_body)
        self.bowl_body_id = self.sim.model.body_name2id(self.bowl.root_body)
        self.ball_body_ids = np.array([self.sim.model.body_name2id(ball.root_body) for ball in self.balls])
        self.lip_site = f"{self.cup.naming_prefix}lip"

    # --- episode ----------------------------------------------------------------------------------
    def _sample_episode(self) -> None:
        bowl_xy = [self.rng.uniform(*self.target_x_range), self.rng.uniform(*self.target_y_range)]
        self.sim.model.body_pos[self.bowl_body_id] = [*bowl_xy, self.table_height]
        self.fraction = float(self.rng.uniform(*self.fraction_range))
        self.sim.forward()
        cup_position, cup_rotation = self.cup_pose()
        n = self.balls_per_layer
        bottom = CUP_BOTTOM + self.ball_radii.max()
        for i, ball in enumerate(self.balls):
            layer, slot = divmod(i, n)
            angle = 2 * np.pi * slot / n + layer * np.pi / n
            jitter = self.rng.uniform(-0.1, 0.1, size=2) * self.ball_radii[i]
            xy = self.ring_radius * np.array([np.cos(angle), np.sin(angle)]) + jitter
            position = cup_position + cup_rotation @ [*xy, bottom + layer * self.layer_height]
            for joint, coordinate in zip(ball.joints, position, strict=True):
                self.sim.data.set_joint_qpos(joint, coordinate)
        self._settle_balls()

    def _settle_balls(self) -> None:
        """Let the stacked balls settle into the cup while the arm is held at its reset pose."""
        qpos = np.array(self.sim.data.qpos)
        robot = np.concatenate([self.arm_qpos_indexes, self.finger_qpos_indexes])
        for _ in range(int(SETTLE_TIME / self.model_timestep)):
            self.sim.step()
            self.sim.data.qpos[robot] = qpos[robot]
            self.sim.data.qvel[self.arm_qvel_indexes] = 0.0
        self.sim.data.qvel[:] = 0.0
        self.sim.forward()

    @staticmethod
    def lattice(ball_radius: float) -> tuple[int, float, float]:
        """Initial stacking of balls of radius up to `ball_radius`: rings of as many balls as fit the cup's
        bottom, each ring turned by half a slot so that it nests in the one below. Returns the balls per
        ring, the ring radius and the height between rings."""
        spacing = BALL_SPACING * 2 * ball_radius
        n = 3
        while spacing / (2 * np.sin(np.pi / (n + 1))) + ball_radius <= CUP_INNER_RADIUS:
            n += 1
        ring = spacing / (2 * np.sin(np.pi / n))
        offset = 2 * ring * np.sin(np.pi / (2 * n))  # horizontal distance to the nearest ball below
        return n, ring, float(np.sqrt(spacing**2 - offset**2))

    @property
    def tool_tip_site(self) -> str:
        """The cup's lip, over which it pours."""
        return self.lip_site

    def cup_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World position of the cup's origin (bottom center) and its rotation matrix."""
        return (
            np.array(self.sim.data.body_xpos[self.cup_body_id]),
            np.array(self.sim.data.body_xmat[self.cup_body_id]).reshape(3, 3),
        )

    def bowl_position(self) -> np.ndarray:
        """Center of the bowl's bottom."""
        return np.array(self.sim.model.body_pos[self.bowl_body_id])

    def ball_positions(self) -> np.ndarray:
        """World positions of the balls' centers, shape (num_balls, 3)."""
        return np.array(self.sim.data.body_xpos[self.ball_body_ids])

    def cup_frame(self, points: np.ndarray) -> np.ndarray:
        """World points in the cup's frame (origin at the bottom center, +z its axis, +x the lip)."""
        cup_position, cup_rotation = self.cup_pose()
        return (points - cup_position) @ cup_rotation

    @staticmethod
    def inside_cup(local: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Which points, given in the cup's frame, lie inside the cup (or within `margin` m of it)."""
        radius = CUP_INNER_RADIUS + np.tan(CUP_FLARE) * np.clip(local[:, 2], 0.0, CUP_HEIGHT) + margin
        return (
            (np.linalg.norm(local[:, :2], axis=1) < radius)
            & (local[:, 2] > -margin)
            & (local[:, 2] < CUP_HEIGHT + margin)
        )

    def ball_masks(self) -> tuple[np.ndarray, np.ndarray]:
        """Which balls are in the cup, and which are in the bowl (and not in the cup)."""
        balls = self.ball_positions()
        in_cup = self.inside_cup(self.cup_frame(balls))
        relative = balls - self.bowl_position()
        in_bowl = (np.linalg.norm(relative[:, :2], axis=1) < BOWL_INNER_RADIUS) & (
            relative[:, 2] < BOWL_HEIGHT
        )
        return in_cup, in_bowl & ~in_cup

    def ball_counts(self) -> tuple[int, int]:
        """Number of balls in the cup and in the bowl."""
        in_cup, in_bowl = self.ball_masks()
        return int(np.sum(in_cup)), int(np.sum(in_bowl))

    def fractions(self) -> tuple[float, float, float]:
        """Fractions of the balls still in the cup, poured into the bowl, and spilled."""
        in_cup, in_bowl = self.ball_counts()
        n = self.num_balls
        return in_cup / n, in_bowl / n, (n - in_cup - in_bowl) / n

    @property
    def goal(self) -> np.ndarray:
        return np.array([*self.bowl_position()[:2], self.fraction], dtype=np.float32)

    @property
    def task_description(self) -> str:
        return f"pour {fraction_words(self.fraction)} of the cup into the bowl"

    def task_state(self) -> np.ndarray:
        """Bowl and cup positions, and the fractions of balls in the cup and in the bowl."""
        in_cup, in_bowl, _ = self.fractions()
        return np.concatenate([self.bowl_position(), self.cup_pose()[0], [in_cup, in_bowl]]).astype(
            np.float32
        )

    # --- outcome ----------------------------------------------------------------------------------
    def _check_success(self) -> bool:
        """The bowl holds the requested fraction (within tolerance) and little was spilled."""
        _, poured, spilled = self.fractions()
        return abs(poured - self.fraction) <= self.pour_tolerance and spilled <= self.spill_tolerance

    def reward(self, action: np.ndarray | None = None) -> float:
        """Sparse: 1 on success. Shaped: minus the pour error and the spilled fraction."""
        if self._check_success():
            return 1.0
        if not self.reward_shaping:
            return 0.0
        _, poured, spilled = self.fractions()
        return -(abs(poured - self.fraction) + spilled)

    def task_metrics(self) -> dict[str, Any]:
        in_cup, poured, spilled = self.fractions()
        return {
            "cup_fraction": in_cup,
            "poured_fraction": poured,
            "spilled_fraction": spilled,
            "pour_error": abs(poured - self.fraction),
        }
