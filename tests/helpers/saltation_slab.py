"""The saltation slab: one wind's friction faces reused stage after stage.

A 4 m × 2 m slab in a 3 m/s log-law wind, ground faces of 0.125 m with u* = 0.143 m/s against
u*t = 0.15 m/s (the `cube` scene's open ground), the `tominaga` law, 3 cm of snow a stage in
5 cm packages on 2 cm voxels. Shared by tests/test_scour.py and
benchmarks/bench_saltation_reuse.py.
"""

import numpy as np

import snow_core as sc
from tests.helpers.meshes import box

WIND = sc.Wind(speed=3.0, direction=(1, 0, 0), roughness=2e-4, reference_height=1.0)


def slab_scene() -> sc.Scene:
    scene = sc.Scene(voxel_size=0.02, half_width=3)
    scene.add_object("ground", *box((-2.0, -1.0, -0.3), (2.0, 1.0, 0.0)), 0.8)
    return scene


def slab_stage(stage: int) -> sc.StageParams:
    """Stage parameters with the same faces every stage, as when the coupler reuses a wind."""
    x, y = np.meshgrid(
        (np.arange(32) + 0.5) * 0.125 - 2.0, (np.arange(16) + 0.5) * 0.125 - 1.0, indexing="ij"
    )
    faces = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, 0.006)])
    p = sc.StageParams()
    p.temperature, p.stage, p.volume = -5.0, stage, 0.03 * 3.0 * 1.6
    p.source_origin, p.source_u, p.source_v = (-3.5, -0.8, 0.5), (3.0, 0, 0), (0, 1.6, 0)
    p.package_radius, p.min_slide_radius = 0.05, 0.025
    p.scour_points = [tuple(q) for q in faces]
    p.scour_sizes = [0.125] * len(faces)
    p.scour_u_star = [0.143] * len(faces)
    p.scour_threshold, p.scour_law = 0.15, "tominaga"
    return p
