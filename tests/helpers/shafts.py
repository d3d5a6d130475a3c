"""Air the grid does not resolve: voxels of the union level set in air, between snow on both
sides of an axis, whose air (the linear interpolants' from the voxel to its two neighbours) is
narrower than half a voxel. Stacked three high they make a needle shaft."""

import numpy as np

import snow_core as sc

GAP = 0.5  # [voxels] as the relaxation's rule (LocalLevelSetUpdater::kUnresolvedGap)


def voxel_lattice(scene: sc.Scene) -> tuple[np.ndarray, np.ndarray]:
    """The union snow phi and solid phi [voxels] on the voxel centres of the scene's bounds."""
    dx = scene.voxel_size
    lo, hi = scene.bounds()
    axes = [
        dx * np.arange(int(np.floor(lo[a] / dx)), int(np.ceil(hi[a] / dx)) + 1) for a in range(3)
    ]
    grid = np.meshgrid(*axes, indexing="ij")
    points = np.stack([g.ravel() for g in grid], 1)
    shape = grid[0].shape
    return (
        scene.sample_phi(points).reshape(shape) / dx,
        scene.sample_solid_phi(points).reshape(shape) / dx,
    )


def unresolved_air(phi: np.ndarray) -> np.ndarray:
    """Mask of the inner voxels (phi without its outer layer) that are unresolved air."""
    inner = (slice(1, -1),) * 3
    c = phi[inner]
    gap = np.zeros(c.shape, bool)
    for a in range(3):
        lo = phi[tuple(slice(0, -2) if b == a else slice(1, -1) for b in range(3))]
        hi = phi[tuple(slice(2, None) if b == a else slice(1, -1) for b in range(3))]
        with np.errstate(divide="ignore", invalid="ignore"):
            width = c / (c - lo) + c / (c - hi)
        gap |= (c > 0) & (lo < 0) & (hi < 0) & (width < GAP)
    return gap


def needle_shafts(scene: sc.Scene, clearance: float = 2.0) -> tuple[int, int]:
    """(voxels of unresolved air with unresolved air above and below them, more than
    `clearance` voxels from every solid; voxels within half a voxel of the interface)."""
    phi, solid = voxel_lattice(scene)
    gap = unresolved_air(phi)
    free = solid[1:-1, 1:-1, 1:-1] > clearance
    shaft = gap[:, :, 1:-1] & gap[:, :, 2:] & gap[:, :, :-2] & free[:, :, 1:-1]
    return int(shaft.sum()), int((np.abs(phi) < 0.5).sum())
