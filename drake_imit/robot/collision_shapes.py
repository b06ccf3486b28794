"""The collision shapes of a robot's links as a table (:class:`CollisionShape`: box, sphere
or convex hull, its pose on its link), read from a plant's scene graph (``shapes_of``;
the scene keeps them, ``robot.scene``). The table clearance takes each shape's
lowest-point candidates from it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydrake.geometry import Box, Convex, Cylinder, Sphere
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    ModelInstanceIndex,
)

from drake_imit.util.errors import ModelError


@dataclass(frozen=True)
class CollisionShape:
    """One collision geometry of a model link, as the model file declares it.

    Attributes
    ----------
    name : str
        The geometry's name (``"hoap2_arms::right_forearm_collision"``).
    body : str
        The link (body) it is fixed to.
    X_BG : array, shape (4, 4)
        Its pose in the body frame (homogeneous transform, metres).
    kind : str
        ``"box"``, ``"sphere"`` or ``"convex"`` (a convex hull of a mesh).
    size_m : array, shape (3,), (1,) or (n, 3)
        Box edge lengths, the sphere radius, or the hull's vertices in the
        geometry frame, metres.
    """

    name: str
    body: str
    X_BG: NDArray[np.float64]
    kind: str
    size_m: NDArray[np.float64]

    def support_points(self) -> NDArray[np.float64]:
        """Points (n, 3) in the body frame, metres, whose lowest height is the shape's
        lowest height (a box's 8 corners; a hull's vertices; a sphere's centre, lower by
        the radius)."""
        if self.kind == "box":
            signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
            p_GQ = 0.5 * signs * self.size_m
        elif self.kind == "convex":
            p_GQ = self.size_m
        else:
            p_GQ = np.zeros((1, 3))
        return p_GQ @ self.X_BG[:3, :3].T + self.X_BG[:3, 3]


CYLINDER_RIM_POINTS = 16
"""A collision cylinder's lowest point is taken among this many points on each rim circle
(an inner bound, 0.6 mm short for a radius of 3 cm)."""


def _cylinder_rims(radius: float, length: float) -> NDArray[np.float64]:
    """Points (2 * CYLINDER_RIM_POINTS, 3) on the rims of a cylinder about z, metres."""
    phi = 2.0 * np.pi * np.arange(CYLINDER_RIM_POINTS) / CYLINDER_RIM_POINTS
    rim = np.column_stack([radius * np.cos(phi), radius * np.sin(phi)])
    return np.vstack(
        [np.column_stack([rim, np.full(len(rim), z)]) for z in (-length / 2, length / 2)]
    )


def shapes_of(
    plant: MultibodyPlant, inspector: Any, model_instance: ModelInstanceIndex, path: Path
) -> tuple[CollisionShape, ...]:
    """The collision geometries (boxes, spheres, convex hulls) of every link of a model in
    a plant registered with a scene graph (``inspector``: its model inspector).

    Raises
    ------
    ModelError
        A collision geometry of another shape (the table clearance of
        ``drake_imit.reproduction.program`` needs each shape's lowest point).
    """
    shapes = []
    for b in plant.GetBodyIndices(model_instance):
        body = plant.get_body(b)
        for gid in plant.GetCollisionGeometriesForBody(body):
            shape = inspector.GetShape(gid)
            X_BG = inspector.GetPoseInFrame(gid).GetAsMatrix4()
            kind, size = _shape_kind_and_size(shape, path, inspector.GetName(gid))
            shapes.append(CollisionShape(inspector.GetName(gid), body.name(), X_BG, kind, size))
    return tuple(shapes)


def _shape_kind_and_size(shape: Any, path: Path, name: str) -> tuple[str, NDArray[np.float64]]:
    """A collision shape's kind (box, sphere, convex) and its size (``CollisionShape``)."""
    if isinstance(shape, Box):
        return "box", np.array([shape.width(), shape.depth(), shape.height()])
    if isinstance(shape, Sphere):
        return "sphere", np.array([shape.radius()])
    if isinstance(shape, Cylinder):
        return "convex", _cylinder_rims(shape.radius(), shape.length())
    if isinstance(shape, Convex):
        hull = shape.GetConvexHull()
        return "convex", np.array([hull.vertex(i) for i in range(hull.num_vertices())])
    raise ModelError(
        f"{path}: collision geometry {name!r} is a "
        f"{type(shape).__name__}; boxes, spheres and convex meshes are supported"
    )
