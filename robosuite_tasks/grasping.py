"""The empty-gripper base of the assistive tasks: the hand starts empty and open, the button grasps.

The Panda's fingers close on an object physically (friction pads). Without more (`grasp_assist=False`,
the Grasp task) friction alone holds it. With `grasp_assist=True` (the Cook task) a *grasp assist* then
holds it: a MuJoCo weld between the hand and the object that engages only while

1. the gripper button is pressed (action entry 8 > 0),
2. the grip site (between the finger pads) is within `grasp_tolerance` of the object's grasp point,
3. the fingers have closed *on* the object: their opening is within `width_tolerance` of the object's
   width there (so neither still open nor closed on air), and
4. for objects with a grasp axis (a handle), the fingers close along it within `grasp_angle_tolerance`.

The weld keeps the pose the object had relative to the hand when it engaged (no snapping), and it
releases as soon as the button opens (action entry 8 < 0). Simulated friction alone lets the cups'
weight and the balls' impacts slip them out of the fingers while pouring; the assist stands for the
firm grasp of a real gripper.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
from robosuite.environments.base import REGISTERED_ENVS
from robosuite.environments.manipulation.manipulation_env import ManipulationEnv
from robosuite.models.arenas import TableArena
from robosuite.models.objects import MujocoObject
from robosuite.models.tasks import ManipulationTask
from robosuite.utils.mjcf_utils import find_elements
from scipy.spatial.transform import Rotation

from robosuite_tasks.assistive_env import AssistiveEnv

#: Gripper button values: robosuite's Panda gripper integrates the sign (+1 closes, -1 opens).
GRIPPER_OPEN, GRIPPER_CLOSE = -1.0, 1.0
#: Collision bit of the grasp handles: they touch only the fingers (not balls, walls or furniture).
HANDLE_BITS = 4
#: Finger joint positions of the fully open Panda gripper, m.
OPEN_FINGERS = (0.04, -0.04)


@dataclass(frozen=True)
class Graspable:
    """An object the grasp assist can hold.

    Attributes:
        obj: The object (with a free joint).
        point: Grasp point in the object's frame, m.
        width: Distance between the finger pads when they are closed on the object there, m.
        axis: Direction (object frame) along which the fingers must close, or `None` for any (a sphere).
    """

    obj: MujocoObject
    point: tuple[float, float, float]
    width: float
    axis: tuple[float, float, float] | None = None


class GraspingEnv(AssistiveEnv):
    """`AssistiveEnv` without a held tool: the gripper starts open and grasps objects for real.

    Subclasses provide `_make_objects` (all scene objects), with the assist `_make_graspables` (those it
    can hold), plus the task hooks of `AssistiveEnv`. `held` is the index of the graspable the assist
    holds (-1: none; always -1 without the assist).

    Args:
        grasp_assist: Hold grasped `graspables` with the weld assist; without it only friction holds.
        grasp_tolerance: Largest distance from the grip site to the grasp point for the assist, m.
        width_tolerance: Largest |finger opening - object width| for the assist, m.
        grasp_angle_tolerance: Largest angle between the fingers' closing direction and a grasp axis, rad.
        **kwargs: `AssistiveEnv` arguments.
    """

    def __init__(
        self,
        grasp_assist: bool = False,
        grasp_tolerance: float = 0.02,
        width_tolerance: float = 0.008,
        grasp_angle_tolerance: float = np.radians(25),
        **kwargs,
    ):
        self.grasp_assist = grasp_assist
        self.grasp_tolerance = grasp_tolerance
        self.width_tolerance = width_tolerance
        self.grasp_angle_tolerance = grasp_angle_tolerance
        self.held = -1
        self.gripper_command = GRIPPER_OPEN
        super().__init__(**kwargs)

    def _make_graspables(self) -> list[Graspable]:
        """The objects (among `_make_objects`) that the grasp assist can hold (asked only with the assist)."""
        raise NotImplementedError

    # --- robosuite hooks --------------------------------------------------------------------------
    def _load_model(self) -> None:
        """Table arena, the Panda at home with an empty hand, the objects, and with the assist one inactive
        weld per graspable."""
        ManipulationEnv._load_model(self)  # AssistiveEnv's would put a tool in the hand
        robot = self.robots[0]
        robot.init_qpos = np.array(self.home_qpos)
        robot.robot_model.set_base_xpos(robot.robot_model.base_xpos_offset["table"](self.table_full_size[0]))
        gripper = robot.gripper["right"]
        for geom in gripper.worldbody.iter("geom"):
            if geom.get("group") == "0":  # the fingers (and hand) also touch the handles
                geom.set("conaffinity", str(int(geom.get("conaffinity", "1")) | HANDLE_BITS))
        self.eef_body = f"{gripper.naming_prefix}eef"
        eef = find_elements(robot.robot_model.worldbody, tags="body", attribs={"name": self.eef_body})
        # A site on the hand that `attach_hand_site` moves onto a point of the held object (e.g. a lip),
        # so that the Jacobian of the arm can track that point.
        self.hand_site = f"{gripper.naming_prefix}held_point"
        eef.append(ET.Element("site", name=self.hand_site, pos="0 0 0", size="0.002", rgba="0 0 0 0"))

        arena = TableArena(table_full_size=self.table_full_size, table_offset=self.table_offset)
        arena.set_origin([0, 0, 0])
        self.objects = self._make_objects()
        self.graspables = self._make_graspables() if self.grasp_assist else []
        self.model = ManipulationTask(
            mujoco_arena=arena, mujoco_robots=[robot.robot_model], mujoco_objects=self.objects
        )
        for graspable in self.graspables:
            weld = ET.Element(
                "weld",
                name=f"grasp_{graspable.obj.name}",
                body1=self.eef_body,
                body2=graspable.obj.root_body,
                active="false",
                solref="0.005 1",
            )
            self.model.equality.append(weld)

    def _setup_references(self) -> None:
        super()._setup_references()
        model = self.sim.model
        self.eef_body_id = model.body_name2id(self.eef_body)
        self.graspable_body_ids = [model.body_name2id(g.obj.root_body) for g in self.graspables]
        self.weld_ids = [model._model.equality(f"grasp_{g.obj.name}").id for g in self.graspables]
        prefix = self.robots[0].gripper["right"].naming_prefix
        self.pad_geom_ids = [model.geom_name2id(f"{prefix}finger{i}_pad_collision") for i in (1, 2)]
        # MuJoCo places a site compiled at its body's origin there, whatever `site_pos` says later.
        model._model.site_sameframe[model.site_name2id(self.hand_site)] = 0

    def _reset_internal(self) -> None:
        """Robot at home (perturbed by `start_noise`) with the gripper open and nothing held, then the
        task's randomization."""
        ManipulationEnv._reset_internal(self)
        self.perturb_start()
        self.sim.data.qpos[self.finger_qpos_indexes] = OPEN_FINGERS
        self.robots[0].gripper["right"].current_action = np.array([1.0, -1.0])
        self.release()
        self.gripper_command = GRIPPER_OPEN
        self._sample_episode()
        self.sim.forward()

    def _pre_action(self, action: np.ndarray, policy_step: bool = False) -> None:
        """The grasp assist (a no-op without graspables): release on an open button; engage once the grasp
        conditions hold."""
        if policy_step:
            self.gripper_command = float(action[-1])
            if self.gripper_command < 0:
                self.release()
            elif self.held < 0:
                candidate = self.graspable_in_hand()
                if candidate >= 0:
                    self.engage(candidate)
        super()._pre_action(action, policy_step)

    # --- grasp assist -----------------------------------------------------------------------------
    def body_pose(self, body_id: int) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation matrix of a body."""
        return (
            np.array(self.sim.data.body_xpos[body_id]),
            np.array(self.sim.data.body_xmat[body_id]).reshape(3, 3),
        )

    def grasp_point(self, index: int) -> np.ndarray:
        """World position of graspable `index`'s grasp point."""
        position, rotation = self.body_pose(self.graspable_body_ids[index])
        return position + rotation @ np.asarray(self.graspables[index].point)

    def finger_axis(self) -> np.ndarray:
        """Unit vector from one finger pad to the other (the closing direction)."""
        pads = self.sim.data.geom_xpos[self.pad_geom_ids]
        return (pads[0] - pads[1]) / np.linalg.norm(pads[0] - pads[1])

    def pad_gap(self) -> float:
        """Distance between the inner faces of the finger pads, m."""
        pads = self.sim.data.geom_xpos[self.pad_geom_ids]
        thickness = 2 * self.sim.model.geom_size[self.pad_geom_ids[0]][1]
        return float(np.linalg.norm(pads[0] - pads[1]) - thickness)

    def grasp_conditions(self, index: int) -> dict[str, bool]:
        """Which of the assist's conditions (besides the pressed button) hold for graspable `index`."""
        graspable = self.graspables[index]
        grip = self.site_pose(self.grip_site)[0]
        aligned = True
        if graspable.axis is not None:
            axis = self.body_pose(self.graspable_body_ids[index])[1] @ np.asarray(graspable.axis)
            aligned = abs(float(axis @ self.finger_axis())) >= np.cos(self.grasp_angle_tolerance)
        return {
            "near": bool(np.linalg.norm(grip - self.grasp_point(index)) <= self.grasp_tolerance),
            "closed_on_object": abs(self.pad_gap() - graspable.width) <= self.width_tolerance,
            "aligned": aligned,
        }

    def graspable_in_hand(self) -> int:
        """Index of the graspable that the closed fingers hold (all conditions met), or -1."""
        for index in range(len(self.graspables)):
            if all(self.grasp_conditions(index).values()):
                return index
        return -1

    def engage(self, index: int) -> None:
        """Weld graspable `index` to the hand in its current pose relative to the hand."""
        hand_position, hand_rotation = self.body_pose(self.eef_body_id)
        position, rotation = self.body_pose(self.graspable_body_ids[index])
        relative = Rotation.from_matrix(hand_rotation.T @ rotation).as_quat()  # x, y, z, w
        weld = self.weld_ids[index]
        self.sim.model.eq_data[weld, 0:3] = 0.0  # anchor at the object's origin
        self.sim.model.eq_data[weld, 3:6] = hand_rotation.T @ (position - hand_position)
        self.sim.model.eq_data[weld, 6:10] = np.roll(relative, 1)  # w, x, y, z
        self.sim.model.eq_data[weld, 10] = 1.0
        self.sim.data._data.eq_active[weld] = 1
        self.held = index

    def release(self) -> None:
        """Deactivate every weld: nothing is held."""
        self.sim.data._data.eq_active[self.weld_ids] = 0
        self.held = -1

    def attach_hand_site(self, world_point: np.ndarray) -> str:
        """Move the hand's helper site onto `world_point` (fixed to the hand from now on); return its name."""
        hand_position, hand_rotation = self.body_pose(self.eef_body_id)
        site_id = self.sim.model.site_name2id(self.hand_site)
        self.sim.model.site_pos[site_id] = hand_rotation.T @ (np.asarray(world_point) - hand_position)
        self.sim.forward()
        return self.hand_site


REGISTERED_ENVS.pop(GraspingEnv.__name__, None)
