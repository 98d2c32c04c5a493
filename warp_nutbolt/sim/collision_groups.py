"""Collision groups of the scene's shapes (Newton's ShapeConfig.collision_group), shared by the
scene and the thread models, which add the nut's and the bolt's shapes."""

from __future__ import annotations

import newton
import numpy as np

GROUP_ROBOT = -2
"""Arm, gripper and ground."""
GROUP_NUT = 1
"""The nut, and under the sdf model the threaded bolt, whose meshes meet."""
GROUP_BOLT_HELIX = 2
"""The helix model's bolt (head and shank): the nut passes it, the thread is the model's."""
GROUP_GRIP_PRISM = 3
"""Under the sdf model's "prism" grip, the nut's outer flats for the fingers: they meet the robot
(and the ground), never the threaded bolt."""


def newton_mesh(mesh) -> newton.Mesh:
    """A Newton mesh from one of our procedural meshes (vertices, triangles)."""
    return newton.Mesh(mesh.vertices.astype(np.float32), mesh.triangles.flatten())
