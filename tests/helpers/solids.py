"""Closed test solids as (points, triangles), made with the scenes' gmsh mesher (a box with
few triangles: :func:`tests.helpers.meshes.box`)."""

import numpy as np

from coupler.case.scenes import Shape, mesh_object


def ground(half=2.0, thickness=0.5, size=None):
    """A slab with its top at z = 0, triangles of about ``size`` (default: one per face)."""
    shape = Shape("box", (-half, -half, -thickness), (2 * half, 2 * half, thickness))
    return mesh_object([shape], size or 2 * half)


def sphere(centre, radius, size=None):
    return mesh_object([Shape("sphere", tuple(centre), radius)], size or radius / 6)


def bowl(centre, radius, size=None):
    """A block with a hemispherical hollow in its top face (a concave bowl)."""
    cx, cy, cz = centre
    block = Shape(
        "box",
        (cx - 1.3 * radius, cy - 1.3 * radius, cz - 1.2 * radius),
        (2.6 * radius, 2.6 * radius, 1.2 * radius),
    )
    hollow = Shape("sphere", (cx, cy, cz), radius, subtract=True)
    return mesh_object([block, hollow], size or radius / 6)


def knife_edge(length, width, height, size=None):
    """A triangular prism lying along x with its sharp edge up (a ridge of zero width)."""
    w, h = width / 2, height
    section = np.array([[-w, 0.0], [w, 0.0], [0.0, h]])
    points = np.array([[x, y, z] for x in (-length / 2, length / 2) for y, z in section])
    # Outward-oriented triangles: two ends and three sides.
    triangles = np.array(
        [[0, 2, 1], [3, 4, 5], [0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4], [2, 0, 3], [2, 3, 5]],
        dtype=np.int32,
    )
    return points, triangles


def plate(centre, extent, thickness, tilt_deg=0.0, size=None, axis=(0, 1, 0)):
    """A box ``extent`` x ``thickness`` centred at ``centre``, turned ``tilt_deg`` about
    ``axis`` through its centre (a panel, a canopy)."""
    cx, cy, cz = centre
    ex, ey = extent
    shape = Shape(
        "box",
        (cx - ex / 2, cy - ey / 2, cz - thickness / 2),
        (ex, ey, thickness),
        (tuple(axis), tilt_deg) if tilt_deg else None,
    )
    return mesh_object([shape], size or max(ex, ey) / 4)
