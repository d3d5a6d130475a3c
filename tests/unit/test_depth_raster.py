"""Surface depth from the depth raster at points on its edges and corners.

Surface points come as float32 (the core's meshes). A point exactly on the raster's far
edge must take the edge node's value (bilinear interpolation reproduces a bilinear raster
exactly), not index past the end; points beyond the raster take the nearest edge's value.
"""

from __future__ import annotations

import numpy as np
import pytest

from coupler.output.files import column_depth_at, depth_image


def bilinear(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return 0.5 + 0.25 * x - 0.125 * y + 0.0625 * x * y


@pytest.mark.parametrize(
    "origin, spacing, shape",
    [((0.0, 0.0), 0.1, (11, 7)), ((-3.7, 12.3), 0.0125, (801, 97)), ((-1.0, 2.0), 0.3, (2, 2))],
)
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_points_on_every_edge_and_corner(origin, spacing, shape, dtype):
    nx, ny = shape
    xs = origin[0] + spacing * np.arange(nx)
    ys = origin[1] + spacing * np.arange(ny)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    raster = depth_image(bilinear(gx, gy), origin, spacing, 1.0)
    x0, x1, y0, y1 = xs[0], xs[-1], ys[0], ys[-1]
    inner_x = np.linspace(x0, x1, 13)
    inner_y = np.linspace(y0, y1, 13)
    corners = [(x, y) for x in (x0, x1) for y in (y0, y1)]
    edges = (
        [(x, y0) for x in inner_x]
        + [(x, y1) for x in inner_x]
        + [(x0, y) for y in inner_y]
        + [(x1, y) for y in inner_y]
    )
    xy = np.array(corners + edges)
    points = np.column_stack([xy, np.zeros(len(xy))]).astype(dtype)
    got = column_depth_at(points, raster)
    p = points.astype(np.float64)
    # float32 depth values and float32 point coordinates: ~1e-7 relative each.
    np.testing.assert_allclose(got, bilinear(p[:, 0], p[:, 1]), rtol=1e-5, atol=1e-6)
    # The four corners are nodes: their values exactly (float32 stored).
    np.testing.assert_allclose(got[:4], bilinear(p[:4, 0], p[:4, 1]), rtol=1e-6, atol=1e-7)


def test_points_beyond_the_raster_take_the_nearest_edge():
    origin, spacing, (nx, ny) = (0.0, 0.0), 0.5, (5, 4)
    xs, ys = spacing * np.arange(nx), spacing * np.arange(ny)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    raster = depth_image(bilinear(gx, gy), origin, spacing, 0.0)
    far = np.array([[10.0, 10.0, 0.0], [-1.0, -1.0, 0.0], [1.0, 99.0, 0.0]], dtype=np.float32)
    nearest = np.array([[xs[-1], ys[-1]], [0.0, 0.0], [1.0, ys[-1]]])
    np.testing.assert_allclose(
        column_depth_at(far, raster), bilinear(nearest[:, 0], nearest[:, 1]), rtol=1e-6
    )


def test_single_row_raster():
    raster = depth_image(np.array([[0.3], [0.7]]), (0.0, 0.0), 1.0, 0.0)  # nx = 2, ny = 1
    points = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, 3.0, 0.0]], dtype=np.float32)
    np.testing.assert_allclose(column_depth_at(points, raster), [0.3, 0.7, 0.5], rtol=1e-6)
