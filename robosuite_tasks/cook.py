"""Cook: the paper's "apple pie" recipe (study 2 of Losey et al.): eggs, flour and an apple into a bowl."""

from __future__ import annotations

from typing import Any

import numpy as np
from robosuite.models.objects import BallObject, BoxObject, MujocoObject
from robosuite.utils.mjcf_utils import find_elements

from robosuite_tasks.descriptions import VectorLayout
from robosuite_tasks.grasping import HANDLE_BITS, Graspable, GraspingEnv
from robosuite_tasks.models import VesselObject, set_collision_bits, set_condim
from robosuite_tasks.pour import (
    BOWL_HEIGHT,
    BOWL_INNER_RADIUS,
    CUP_BOTTOM,
    CUP_FLARE,
    CUP_HANDLE_GAP,
    CUP_HANDLE_HEIGHT,
    CUP_HEIGHT,
    CUP_INNER_RADIUS,
    SLIDE_AXES,
    Pour,
    fraction_words,
)

#: The recipe's sub-tasks, in order, and the mode that runs all of them.
SUBTASKS = ("eggs", "flour", "apple")
MODES = (*SUBTASKS, "recipe")
#: Collision bits (contype, conaffinity): container walls touch only balls and other containers; a
#: container's bottom also touches the furniture (so that walls never pile up contacts on the shelf);
#: furniture (table, shelf, bowl, bin, dish, apple) and balls touch the robot; the handles touch only the
#: fingers (`HANDLE_BITS`). The robot never touches container walls, nor the containers the bowl.
WALL_BITS, BOTTOM_BITS, FURNITURE_BITS, BALL_BITS, BOWL_BITS = (2, 2), (8, 10), (1, 9), (3, 3), (1, 1)
SHELF_CENTER, SHELF_HALF_SIZE = np.array([0.15, 0.0]), np.array([0.08, 0.36, 0.04])
#: Where the egg container, the flour container and the apple stand on the shelf (y, m).
EGGS_Y, FLOUR_Y, APPLE_Y = 0.22, 0.0, -0.22
SHELF_JITTER = 0.015
BIN_INNER_RADIUS, BIN_HEIGHT = 0.1, 0.1
APPLE_RADIUS = 0.028
DISH_INNER_RADIUS, DISH_HEIGHT = 0.018, 0.012
BOWL_XY, BIN_XY, LAYOUT_JITTER = np.array([-0.07, -0.08]), np.array([-0.1, 0.24]), 0.015
#: The grip bar of a container's handle, in the container's frame, and its thickness across the fingers.
HANDLE_POINT = (-(CUP_INNER_RADIUS + 0.004 + CUP_HANDLE_GAP), 0.0, CUP_HANDLE_HEIGHT)
HANDLE_WIDTH = 0.012


class Cook(GraspingEnv):
    """A shelf with an egg container, a flour container (both full of balls) and an apple in a dish; a
    mixing bowl and a recycling bin on the table. The robot starts with an empty, open gripper.

    The recipe: (1) *eggs*: pick up the egg container, pour (nearly) all of it into the bowl, drop the
    container into the bin; (2) *flour*: pick up the flour, pour the requested fraction, put the
    container back on the shelf, upright, at the requested place; (3) *apple*: grasp the apple, place it
    in the bowl, stir with it (full turns about the bowl's axis while holding it inside the bowl) and let
    go. `subtask` chooses one sub-task or the whole `recipe`; every mode starts from the home pose with
    the full scene. Grasps use the assist of `GraspingEnv` (containers by their handle, the apple
    anywhere around its center).

    The hidden goal is continuous: where the bowl and the bin stand, which fraction of the flour to pour
    and where (y) on the shelf to return it. The bowl and bin are shifted a little per episode, or
    re-arranged over the table with `rearrange` (as the paper did for the full recipe).

    A ball counts as *poured* while inside the bowl, and as *spilled* when in neither its container,
    the bowl nor the bin (what is left in the egg container goes to the recycling with it).

    Args:
        subtask: "eggs", "flour", "apple" or "recipe".
        rearrange: Place the bowl and the bin anywhere in their regions (the bin on the other side).
        num_egg_balls: Balls in the egg container.
        num_flour_balls: Balls in the flour container.
        ball_radius: Mean radius of the balls, m.
        ball_size_spread: Relative spread of the ball radii.
        flour_fraction_range: Range of the requested flour fraction.
        return_y_range: Range of the requested place (y) of the flour on the shelf, m.
        eggs_min_poured: Smallest poured fraction of the eggs that counts as "poured".
        pour_tolerance: Largest |poured - requested| flour fraction.
        spill_tolerance: Largest spilled fraction of either container.
        return_tolerance: Largest distance of the returned flour from its requested place, m.
        upright_tolerance: Largest tilt of the returned flour container, rad.
        stir_passes: Full turns about the bowl's axis that make a stir.
        **kwargs: `GraspingEnv` arguments (grasp assist tolerances, control rate, cameras, seed); the
            assist is always on.
    """

    home_qpos = Pour.home_qpos
    goal_names = ("bowl_x", "bowl_y", "bin_x", "bin_y", "flour_fraction", "flour_return_y")
    task_state_names = (
        *(f"eggs_container_{n}" for n in ("x", "y", "z", "qw", "qx", "qy", "qz")),
        *(f"flour_container_{n}" for n in ("x", "y", "z", "qw", "qx", "qy", "qz")),
        "apple_x",
        "apple_y",
        "apple_z",
        "bowl_x",
        "bowl_y",
        "bin_x",
        "bin_y",
        "eggs_in_bowl",
        "flour_in_bowl",
        "held_object",
    )
    goal_units = ("m", "m", "m", "m", "1", "m")
    goal_description = (
        "where the bowl and the bin stand (x, y), the fraction of the flour to pour, and where on the shelf "
        "(y) to return the flour container"
    )
    task_state_feature = VectorLayout.from_names(
        "poses (position, w-x-y-z quaternion) of the egg and flour containers, the apple's position, the "
        "bowl's and bin's positions, the fractions of eggs and flour in the bowl, and which object is held",
        task_state_names,
        ("m",) * 3 + ("1",) * 4 + ("m",) * 3 + ("1",) * 4 + ("m",) * 7 + ("1",) * 3,
    )

    def __init__(
        self,
        subtask: str = "recipe",
        rearrange: bool = False,
        num_egg_balls: int = 20,
        num_flour_balls: int = 24,
        ball_radius: float = 0.006,
        ball_size_spread: float = 0.1,
        flour_fraction_range: tuple[float, float] = (0.25, 0.75),
        return_y_range: tuple[float, float] = (-0.06, 0.06),
        eggs_min_poured: float = 0.85,
        pour_tolerance: float = 0.1,
        spill_tolerance: float = 0.1,
        return_tolerance: float = 0.04,
        upright_tolerance: float = np.radians(20),
        stir_passes: float = 2.0,
        **kwargs: Any,
    ):
        if subtask not in MODES:
            raise ValueError(f"Unknown subtask {subtask!r}; valid subtasks: {', '.join(MODES)}.")
        if min(num_egg_balls, num_flour_balls) < 20:
            raise ValueError(
                f"Each container needs at least 20 balls (the liquid proxy), got {num_egg_balls} eggs "
                f"and {num_flour_balls} flour."
            )
        self.subtask = subtask
        self.rearrange = rearrange
        spread = np.linspace(1 - ball_size_spread, 1 + ball_size_spread, num_egg_balls + num_flour_balls)
        self.ball_radii = ball_radius * spread[np.random.default_rng(0).permutation(spread.size)]
        self.num_balls = {"eggs": num_egg_balls, "flour": num_flour_balls}
        self.balls_per_layer, self.ring_radius, self.layer_height = Pour.lattice(self.ball_radii.max())
        largest = max(self.num_balls.values())
        layers = int(np.ceil(largest / self.balls_per_layer))
        if CUP_BOTTOM + 2 * self.ball_radii.max() + (layers - 1) * self.layer_height > CUP_HEIGHT:
            raise ValueError(
                f"{largest} balls of radius up to {self.ball_radii.max():.4f} m do not fit a cup."
            )
        self.flour_fraction_range = flour_fraction_range
        self.return_y_range = return_y_range
        self.eggs_min_poured = eggs_min_poured
        self.pour_tolerance = pour_tolerance
        self.spill_tolerance = spill_tolerance
        self.return_tolerance = return_tolerance
        self.upright_tolerance = upright_tolerance
        self.stir_passes = stir_passes
        self.flour_fraction = float(np.mean(flour_fraction_range))
        self.return_y = 0.0
        self.stir_angle, self.previous_stir_angle = 0.0, None
        super().__init__(grasp_assist=True, **kwargs)

    # --- model ------------------------------------------------------------------------------------
    def _make_objects(self) -> list[MujocoObject]:
        def container(name: str, rgba: tuple[float, ...]) -> VesselObject:
            vessel = VesselObject(
                name,
                CUP_INNER_RADIUS,
                CUP_HEIGHT,
                rgba=rgba,
                handle_gap=CUP_HANDLE_GAP,
                handle_height=CUP_HANDLE_HEIGHT,
                flare=CUP_FLARE,
                friction=1.0,
                solid_handle=True,
                joints="default",
            )
            set_collision_bits(vessel, *WALL_BITS)
            for geom in vessel.get_obj().iter("geom"):
                bits = {"handle": (HANDLE_BITS, HANDLE_BITS), "bottom": BOTTOM_BITS}
                part = geom.get("name", "").rsplit("_", 1)[-1]
                if geom.get("group") == "0" and part in bits:
                    geom.set("contype", str(bits[part][0]))
                    geom.set("conaffinity", str(bits[part][1]))
                if geom.get("group") == "0" and part == "bottom":
                    # Torsional friction: without it a container on the shelf spins about its axis.
                    geom.set("condim", "4")
                    geom.set("friction", "1 0.05 0.0001")
            return vessel

        self.containers = {
            "eggs": container("eggs", (0.95, 0.85, 0.6, 0.5)),
            "flour": container("flour", (0.6, 0.75, 0.95, 0.5)),
        }
        self.bowl = VesselObject(
            "bowl",
            BOWL_INNER_RADIUS,
            BOWL_HEIGHT,
            wall=0.005,
            n_walls=24,
            rgba=(0.8, 0.3, 0.2, 1),
            bottom_depth=0.02,
        )
        self.bin = VesselObject(
            "bin",
            BIN_INNER_RADIUS,
            BIN_HEIGHT,
            wall=0.005,
            n_walls=24,
            rgba=(0.2, 0.55, 0.25, 1),
            bottom_depth=0.02,
        )
        self.dish = VesselObject("dish", DISH_INNER_RADIUS, DISH_HEIGHT, n_walls=12, rgba=(0.9, 0.9, 0.85, 1))
        self.shelf = BoxObject("shelf", size=SHELF_HALF_SIZE, rgba=(0.6, 0.45, 0.3, 1), joints=None)
        self.apple = BallObject(
            "apple", size=[APPLE_RADIUS], rgba=(0.8, 0.1, 0.1, 1), density=600.0, friction=(1.5, 0.01, 0.001)
        )
        for furniture in (self.bin, self.dish, self.shelf, self.apple):
            set_collision_bits(furniture, *FURNITURE_BITS)
        # As in Pour, the containers pour from inside the bowl's rim: the bowl touches all but them.
        set_collision_bits(self.bowl, *BOWL_BITS)
        colors = {"eggs": (1.0, 0.8, 0.1, 1), "flour": (0.97, 0.97, 0.93, 1)}
        self.balls: dict[str, list[BallObject]] = {}
        radii = iter(self.ball_radii)
        for name, count in self.num_balls.items():
            # Frictionless balls (condim 1, and priority over the geoms they touch) flow like a liquid;
            # three slide joints replace the free joint, as in Pour.
            self.balls[name] = [
                BallObject(
                    f"{name}_ball{i}",
                    size=[next(radii)],
                    rgba=colors[name],
                    density=1000.0,
                    joints=[
                        {"name": axis, "type": "slide", "axis": direction} for axis, direction in SLIDE_AXES
                    ],
                )
                for i in range(count)
            ]
        for ball in (*self.balls["eggs"], *self.balls["flour"]):
            set_collision_bits(ball, *BALL_BITS)
            set_condim(ball, 1)
            for geom in ball.get_obj().iter("geom"):
                geom.set("priority", "1")
        return [
            self.shelf,
            self.bowl,
            self.bin,
            self.dish,
            *self.containers.values(),
            self.apple,
            *self.balls["eggs"],
            *self.balls["flour"],
        ]

    def _make_graspables(self) -> list[Graspable]:
        handle = {"point": HANDLE_POINT, "width": HANDLE_WIDTH, "axis": (0.0, 1.0, 0.0)}
        return [
            Graspable(self.containers["eggs"], **handle),
            Graspable(self.containers["flour"], **handle),
            Graspable(self.apple, (0.0, 0.0, 0.0), 2 * APPLE_RADIUS),
        ]

    def _load_model(self) -> None:
        super()._load_model()
        table = find_elements(self.model.worldbody, tags="geom", attribs={"name": "table_collision"})
        table.set("conaffinity", str(FURNITURE_BITS[1]))

    def _setup_references(self) -> None:
        super()._setup_references()
        body = self.sim.model.body_name2id
        self.container_body_ids = {name: body(c.root_body) for name, c in self.containers.items()}
        self.bowl_body_id, self.bin_body_id = body(self.bowl.root_body), body(self.bin.root_body)
        self.dish_body_id, self.shelf_body_id = body(self.dish.root_body), body(self.shelf.root_body)
        self.apple_body_id = body(self.apple.root_body)
        self.ball_body_ids = {
            name: np.array([body(ball.root_body) for ball in balls]) for name, balls in self.balls.items()
        }
        self.lip_sites = {name: f"{c.naming_prefix}lip" for name, c in self.containers.items()}

    # --- episode ----------------------------------------------------------------------------------
    def _sample_episode(self) -> None:
        rng = self.rng
        if self.rearrange:
            side = rng.choice([-1.0, 1.0])
            bowl = [rng.uniform(-0.12, -0.04), -side * rng.uniform(0.0, 0.15)]
            bin_xy = [rng.uniform(-0.14, -0.08), side * rng.uniform(0.22, 0.26)]
        else:
            bowl = BOWL_XY + rng.uniform(-LAYOUT_JITTER, LAYOUT_JITTER, size=2)
            bin_xy = BIN_XY + rng.uniform(-LAYOUT_JITTER, LAYOUT_JITTER, size=2)
        self.sim.model.body_pos[self.bowl_body_id] = [*bowl, self.table_height]
        self.sim.model.body_pos[self.bin_body_id] = [*bin_xy, self.table_height]
        self.sim.model.body_pos[self.shelf_body_id] = [*SHELF_CENTER, self.table_height + SHELF_HALF_SIZE[2]]
        self.flour_fraction = float(rng.uniform(*self.flour_fraction_range))
        self.return_y = float(rng.uniform(*self.return_y_range))
        top = self.shelf_top
        for name, y in (("eggs", EGGS_Y), ("flour", FLOUR_Y)):
            xy = [SHELF_CENTER[0], y + rng.uniform(-SHELF_JITTER, SHELF_JITTER)]
            self.sim.data.set_joint_qpos(self.containers[name].joints[0], [*xy, top, 1.0, 0.0, 0.0, 0.0])
        dish_xy = [SHELF_CENTER[0], APPLE_Y + rng.uniform(-SHELF_JITTER, SHELF_JITTER)]
        self.sim.model.body_pos[self.dish_body_id] = [*dish_xy, top]
        self.sim.data.set_joint_qpos(self.apple.joints[0], [*dish_xy, top + APPLE_RADIUS + 0.006, 1, 0, 0, 0])
        self.sim.forward()
        for name, balls in self.balls.items():
            self._fill(name, balls)
        Pour._settle_balls(self)  # holds the arm and fingers while the balls (and objects) settle
        self.stir_angle, self.previous_stir_angle = 0.0, None

    def _fill(self, name: str, balls: list[BallObject]) -> None:
        """Stack a container's balls in rings (Pour's lattice), with a little random jitter."""
        position, rotation = self.container_pose(name)
        n = self.balls_per_layer
        bottom = CUP_BOTTOM + self.ball_radii.max()
        for i, ball in enumerate(balls):
            layer, slot = divmod(i, n)
            angle = 2 * np.pi * slot / n + layer * np.pi / n
            xy = self.ring_radius * np.array([np.cos(angle), np.sin(angle)])
            xy = xy + self.rng.uniform(-0.1, 0.1, size=2) * self.ball_radii.max()
            point = position + rotation @ [*xy, bottom + layer * self.layer_height]
            for joint, coordinate in zip(ball.joints, point, strict=True):
                self.sim.data.set_joint_qpos(joint, coordinate)

    def _post_action(self, action: np.ndarray):
        self._count_stirring()
        return super()._post_action(action)

    # --- scene queries ----------------------------------------------------------------------------
    @property
    def shelf_top(self) -> float:
        """Height of the shelf's top, m."""
        return self.table_height + 2 * SHELF_HALF_SIZE[2]

    def container_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """World position of a container's origin (bottom center) and its rotation matrix."""
        return self.body_pose(self.container_body_ids[name])

    def container_quat(self, name: str) -> np.ndarray:
        """A container's orientation, (w, x, y, z)."""
        return np.array(self.sim.data.body_xquat[self.container_body_ids[name]])

    def bowl_position(self) -> np.ndarray:
        """Center of the bowl's bottom."""
        return np.array(self.sim.model.body_pos[self.bowl_body_id])

    def bin_position(self) -> np.ndarray:
        """Center of the bin's bottom."""
        return np.array(self.sim.model.body_pos[self.bin_body_id])

    def apple_position(self) -> np.ndarray:
        """Center of the apple."""
        return np.array(self.sim.data.body_xpos[self.apple_body_id])

    def ball_positions(self, name: str) -> np.ndarray:
        """World positions of a container's balls, shape (balls, 3)."""
        return np.array(self.sim.data.body_xpos[self.ball_body_ids[name]])

    def container_frame(self, name: str, points: np.ndarray) -> np.ndarray:
        """World points in a container's frame."""
        position, rotation = self.container_pose(name)
        return (points - position) @ rotation

    def inside(
        self, center: np.ndarray, inner_radius: float, height: float, points: np.ndarray
    ) -> np.ndarray:
        """Which points lie inside an upright cylinder standing on `center`."""
        relative = points - center
        return (
            (np.linalg.norm(relative[:, :2], axis=1) < inner_radius)
            & (relative[:, 2] > 0)
            & (relative[:, 2] < height)
        )

    def fractions(self, name: str) -> tuple[float, float, float]:
        """Fractions of a container's balls still in it, poured into the bowl, and spilled."""
        balls = self.ball_positions(name)
        in_container = Pour.inside_cup(self.container_frame(name, balls))
        in_bowl = self.inside(self.bowl_position(), BOWL_INNER_RADIUS, BOWL_HEIGHT, balls) & ~in_container
        in_bin = self.inside(self.bin_position(), BIN_INNER_RADIUS, BIN_HEIGHT, balls)
        n = len(balls)
        return in_container.sum() / n, in_bowl.sum() / n, (~(in_container | in_bowl | in_bin)).sum() / n

    def tilt(self, name: str) -> float:
        """Angle between a container's axis and the vertical, rad."""
        axis = self.container_pose(name)[1][:, 2]
        return float(np.arccos(np.clip(axis[2], -1.0, 1.0)))

    def holding(self, name: str) -> bool:
        """Whether the grasp assist holds the named object ("eggs", "flour" or "apple")."""
        return self.held == ("eggs", "flour", "apple").index(name)

    def eggs_in_bin(self) -> bool:
        """The egg container, let go, lies inside the bin."""
        position = self.container_pose("eggs")[0][None]
        inside = self.inside(self.bin_position(), BIN_INNER_RADIUS, BIN_HEIGHT, position)[0]
        return bool(inside and not self.holding("eggs"))

    def flour_return_error(self) -> float:
        """Distance of the flour container from its requested place on the shelf, m."""
        position = self.container_pose("flour")[0]
        return float(np.linalg.norm(position[:2] - [SHELF_CENTER[0], self.return_y]))

    def flour_on_shelf(self) -> bool:
        """The flour container, let go, stands on the shelf (its bottom on the shelf's top)."""
        position = self.container_pose("flour")[0]
        on_top = abs(position[2] - self.shelf_top) < 0.01
        within = np.all(np.abs(position[:2] - SHELF_CENTER) <= SHELF_HALF_SIZE[:2])
        return bool(on_top and within and not self.holding("flour"))

    def apple_in_bowl(self) -> bool:
        """The apple, let go, lies in the bowl."""
        inside = self.inside(
            self.bowl_position(), BOWL_INNER_RADIUS, BOWL_HEIGHT, self.apple_position()[None]
        )
        return bool(inside[0] and not self.holding("apple"))

    def _count_stirring(self) -> None:
        """Accumulate the angle the held apple turns about the bowl's axis while inside the bowl."""
        apple = self.apple_position()
        relative = apple - self.bowl_position()
        inside = self.inside(self.bowl_position(), BOWL_INNER_RADIUS, BOWL_HEIGHT, apple[None])[0]
        if not (inside and self.holding("apple") and np.linalg.norm(relative[:2]) > 0.005):
            self.previous_stir_angle = None
            return
        angle = float(np.arctan2(relative[1], relative[0]))
        if self.previous_stir_angle is not None:
            self.stir_angle += float(np.angle(np.exp(1j * (angle - self.previous_stir_angle))))
        self.previous_stir_angle = angle

    @property
    def stirred_passes(self) -> float:
        """Full turns of the stir inside the bowl (either direction)."""
        return abs(self.stir_angle) / (2 * np.pi)

    # --- goal and observations --------------------------------------------------------------------
    @property
    def goal(self) -> np.ndarray:
        return np.array(
            [*self.bowl_position()[:2], *self.bin_position()[:2], self.flour_fraction, self.return_y],
            dtype=np.float32,
        )

    @property
    def task_description(self) -> str:
        side = "left" if self.return_y > 0.02 else "right" if self.return_y < -0.02 else "middle"
        steps = {
            "eggs": "pour the eggs into the bowl and drop their container into the recycling bin",
            "flour": f"pour {fraction_words(self.flour_fraction)} of the flour into the bowl and put it back "
            f"on the {side} of the shelf",
            "apple": "put the apple in the bowl and stir",
        }
        if self.subtask == "recipe":
            return "apple pie: " + ", then ".join(steps.values())
        return steps[self.subtask]

    def task_state(self) -> np.ndarray:
        """What a person sees: container poses, apple, bowl and bin, the bowl's contents, what is held."""
        return np.concatenate(
            [
                self.container_pose("eggs")[0],
                self.container_quat("eggs"),
                self.container_pose("flour")[0],
                self.container_quat("flour"),
                self.apple_position(),
                self.bowl_position()[:2],
                self.bin_position()[:2],
                [self.fractions("eggs")[1], self.fractions("flour")[1], self.held],
            ]
        ).astype(np.float32)

    # --- outcome ----------------------------------------------------------------------------------
    def subtask_checks(self) -> dict[str, Any]:
        """Every check of every sub-task, and whether each sub-task and the recipe succeed."""
        _, eggs_poured, eggs_spilled = self.fractions("eggs")
        _, flour_poured, flour_spilled = self.fractions("flour")
        checks: dict[str, Any] = {
            "eggs_poured_fraction": eggs_poured,
            "eggs_spilled_fraction": eggs_spilled,
            "eggs_in_bin": self.eggs_in_bin(),
            "flour_poured_fraction": flour_poured,
            "flour_spilled_fraction": flour_spilled,
            "flour_pour_error": abs(flour_poured - self.flour_fraction),
            "flour_on_shelf": self.flour_on_shelf(),
            "flour_upright": self.tilt("flour") <= self.upright_tolerance,
            "flour_return_error": self.flour_return_error(),
            "apple_in_bowl": self.apple_in_bowl(),
            "stir_passes": self.stirred_passes,
            "held_object": self.held,
            # milestones on the way, so how far an unfinished attempt got can be told from `info`
            **{f"{name}_held": self.holding(name) for name in SUBTASKS},
            "eggs_poured": bool(eggs_poured >= self.eggs_min_poured),
            "flour_metered": bool(abs(flour_poured - self.flour_fraction) <= self.pour_tolerance),
            "apple_stirred": bool(self.stirred_passes >= self.stir_passes),
        }
        checks["eggs_success"] = bool(
            eggs_poured >= self.eggs_min_poured
            and eggs_spilled <= self.spill_tolerance
            and checks["eggs_in_bin"]
        )
        checks["flour_success"] = bool(
            checks["flour_pour_error"] <= self.pour_tolerance
            and flour_spilled <= self.spill_tolerance
            and checks["flour_on_shelf"]
            and checks["flour_upright"]
            and checks["flour_return_error"] <= self.return_tolerance
        )
        checks["apple_success"] = bool(checks["apple_in_bowl"] and self.stirred_passes >= self.stir_passes)
        checks["recipe_success"] = all(checks[f"{name}_success"] for name in SUBTASKS)
        return checks

    def _check_success(self) -> bool:
        """The active sub-task's success (all three for `recipe`)."""
        return bool(self.subtask_checks()[f"{self.subtask}_success"])

    def reward(self, action: np.ndarray | None = None) -> float:
        """Sparse: 1 on success of the active sub-task (or the recipe)."""
        return float(self._check_success())

    def task_metrics(self) -> dict[str, Any]:
        return self.subtask_checks()
