"""Procedural MuJoCo models of the assistive scenes: a fork, cups and bowls, built from robosuite geoms."""

from __future__ import annotations

import numpy as np
from robosuite.models.objects import CompositeObject, MujocoObject
from robosuite.utils.mjcf_utils import add_to_dict

#: Collision bits: held vessels touch only the balls (not the robot or the table); balls touch everything.
WORLD_BITS = 1
VESSEL_BITS = 2
BALL_BITS = WORLD_BITS | VESSEL_BITS


def set_collision_bits(obj: MujocoObject, contype: int, conaffinity: int) -> None:
    """Set MuJoCo's `contype`/`conaffinity` bits of all the object's collision geoms."""
    for geom in obj.get_obj().iter("geom"):
        if geom.get("group") != "0":
            continue
        geom.set("contype", str(contype))
        geom.set("conaffinity", str(conaffinity))


def set_condim(obj: MujocoObject, condim: int) -> None:
    """Set the contact dimensionality of all the object's collision geoms (1: frictionless)."""
    for geom in obj.get_obj().iter("geom"):
        if geom.get("group") == "0":
            geom.set("condim", str(condim))


class ForkObject(CompositeObject):
    """A fork along its local +z axis: handle from z=0 down to four tines that end at the `tip` site.

    The fork is visual only, so it never pushes the food. The object origin is where the fingers hold the
    handle, `grip_half_width` off its axis on either side.

    Args:
        name: Object name (prefix of every element).
        length: Distance from the grip point to the tine tips, in meters.
        rgba: Color of the fork.
    """

    grip_half_width = 0.005

    def __init__(self, name: str, length: float = 0.13, rgba: tuple[float, ...] = (0.78, 0.8, 0.82, 1.0)):
        args: dict = {}
        tine_length = 0.035
        parts = [
            ("handle", (self.grip_half_width, 0.003, 0.045), (0.0, 0.0, 0.01)),
            ("neck", (0.0025, 0.002, 0.012), (0.0, 0.0, length - tine_length - 0.012)),
            ("bridge", (0.011, 0.002, 0.003), (0.0, 0.0, length - tine_length)),
        ]
        parts += [
            (f"tine{i}", (0.0012, 0.0015, tine_length / 2), (x, 0.0, length - tine_length / 2))
            for i, x in enumerate(np.linspace(-0.0095, 0.0095, 4))
        ]
        for part, size, pos in parts:
            add_to_dict(
                dic=args,
                geom_types="box",
                geom_locations=pos,
                geom_quats=None,
                geom_sizes=size,
                geom_names=part,
                geom_rgbas=rgba,
                geom_materials=None,
                geom_frictions=None,
                geom_condims=None,
                obj_types="visual",
            )
        super().__init__(
            name=name,
            total_size=(0.012, 0.006, length / 2),
            locations_relative_to_center=True,
            joints=None,
            sites=[{"name": "tip", "pos": f"0 0 {length}", "size": "0.003", "rgba": "1 0 0 0"}],
            **args,
        )


class VesselObject(CompositeObject):
    """An open cylinder with a flat bottom (a cup, glass or bowl) made of box walls and a disc.

    The origin is the center of the bottom's lower face, +z points out of the opening. The `lip` site is
    on the rim at +x. With `handle_gap > 0`, a (visual) mug handle stands at -x, its grip bar
    `handle_gap` away from the wall, `handle_half_width` thick along y and centered at `handle_height`.

    Args:
        name: Object name.
        inner_radius: Radius of the inside, in meters.
        height: Outer height, in meters.
        wall: Thickness of the walls and the bottom.
        n_walls: Number of boxes approximating the round wall.
        rgba: Color.
        density: Density of the material (kg/m³).
        handle_gap: Distance from the outer wall to the handle's grip bar (0: no handle).
        handle_half_width: Half-thickness of the grip bar across the handle, m.
        handle_height: Height of the grip bar's center above the origin, m.
        joints: Joints of the object (`None` for one fixed in place or attached to the robot).
    """

    def __init__(
        self,
        name: str,
        inner_radius: float,
        height: float,
        wall: float = 0.004,
        n_walls: int = 16,
        rgba: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0),
        density: float = 500.0,
        handle_gap: float = 0.0,
        handle_half_width: float = 0.006,
        handle_height: float = 0.0,
        joints: list | None = None,
    ):
        self.inner_radius = inner_radius
        self.outer_radius = inner_radius + wall
        self.height = height
        args: dict = {}

        def add(kind: str, gname: str, size, pos, quat=None, obj_type: str = "all") -> None:
            add_to_dict(
                dic=args,
                geom_types=kind,
                geom_locations=tuple(pos),
                geom_quats=None if quat is None else tuple(quat),
                geom_sizes=tuple(size),
                geom_names=gname,
                geom_rgbas=rgba,
                geom_materials=None,
                geom_frictions=(0.5, 0.005, 0.0001),
                geom_condims=3,
                obj_types=obj_type,
            )

        outer = inner_radius + wall
        add("cylinder", "bottom", (outer, wall / 2), (0.0, 0.0, wall / 2))
        half_width = outer * np.tan(np.pi / n_walls)
        for i in range(n_walls):
            angle = 2 * np.pi * i / n_walls
            center = (inner_radius + wall / 2) * np.array([np.cos(angle), np.sin(angle)])
            quat = (np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2))
            add("box", f"wall{i}", (wall / 2, half_width, height / 2), (*center, height / 2), quat)
        if handle_gap > 0:
            bar_x = -(outer + handle_gap)
            add(
                "box", "handle", (0.004, handle_half_width, 0.03), (bar_x, 0.0, handle_height), None, "visual"
            )
            for end in (-1, 1):
                z = handle_height + end * 0.026
                add(
                    "box",
                    f"handle_arm{end + 1}",
                    (handle_gap / 2, 0.004, 0.004),
                    (bar_x / 2 - outer / 2, 0.0, z),
                    None,
                    "visual",
                )
        super().__init__(
            name=name,
            total_size=(outer, outer, height / 2),
            locations_relative_to_center=True,
            joints=joints,
            density=density,
            sites=[{"name": "lip", "pos": f"{outer} 0 {height}", "size": "0.003", "rgba": "1 0 0 0"}],
            **args,
        )
