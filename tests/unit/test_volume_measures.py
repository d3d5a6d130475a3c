"""The core's two volume measures on analytic snow layers: ``snow_volume`` (the one-voxel
ramp Heaviside summed over the snows' union less the solids') and the column depth of
``depth_raster``, against the exact volume of flat layers of 0.5-4 voxels and a spherical
shell. A layer is made exactly: the snow grid of a scene whose solid is the layer's top is
loaded into a scene whose solid is its bottom."""

import numpy as np
import pytest

import snow_core as sc
from tests.helpers.meshes import box, icosphere

VOXEL = 0.02


def layered(tmp_path, bottom, top, name="ground"):
    """A scene with solid `bottom` and snow `top` (both (points, triangles))."""
    upper = sc.Scene(voxel_size=VOXEL, half_width=3)
    upper.add_object(name, *top, 0.5)
    upper.save(str(tmp_path / "top.vdb"))
    scene = sc.Scene(voxel_size=VOXEL, half_width=3)
    scene.add_object(name, *bottom, 0.5)
    scene.load(str(tmp_path / "top.vdb"))
    return scene


@pytest.mark.parametrize("offset", [0.0, 20.0])
@pytest.mark.parametrize("voxels", [0.5, 1.0, 2.0, 4.0])
def test_flat_layer_volume_and_depth(tmp_path, voxels, offset):
    # A 1 m square slab under a layer `voxels` thick, at the origin and 20 m from it (a
    # surface integral of x . n would weigh the far slab's faces by 20 m): the volume is area x
    # thickness. The ramp Heaviside is exact for a plane; only the layer's vertical rim, where
    # the distance to a convex edge is not planar, may differ, by at most half a voxel's
    # cross-section per metre of rim (its affected voxels lie within a voxel of the edge).
    t = voxels * VOXEL
    lo, hi = (offset - 0.5, -0.5, -0.2), (offset + 0.5, 0.5, 0.0)
    scene = layered(tmp_path, box(lo, hi), box(lo, (hi[0], hi[1], t)))
    rim = 4.0 * 0.5 * VOXEL**2
    assert abs(scene.snow_volume() - 1.0 * t) <= rim
    # The depth raster reads the thickness everywhere over the slab, within 1 %.
    depth = np.asarray(scene.depth_raster((offset - 0.4, -0.4), 0.01, 81, 81))
    assert depth.mean() == pytest.approx(t, rel=0.01)
    assert depth.min() > 0.9 * t  # a cover everywhere, however thin


def test_spherical_shell_volume(tmp_path):
    # A 2-voxel shell on a sphere of radius 0.4 m: 4/3 pi (r2^3 - r1^3). The icosphere's
    # facets sit inside the sphere by at most (1 - cos(half the facet angle)) r, the same for
    # both radii, so the shell keeps its volume to the second order.
    r1, r2 = 0.4, 0.4 + 2 * VOXEL
    scene = layered(tmp_path, icosphere((0, 0, 0), r1, 4), icosphere((0, 0, 0), r2, 4), "ball")
    exact = 4.0 / 3.0 * np.pi * (r2**3 - r1**3)
    assert scene.snow_volume() == pytest.approx(exact, rel=0.02)
