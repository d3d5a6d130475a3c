"""The mass-consistent adjustment removes a wind's divergence and nothing else.

Three checks with known answers:

- a divergence-free field plus the gradient of a potential comes back as the divergence-free
  field, with an error that falls as h² (the scheme is second order), so the tolerance is a
  convergence rate, not a measured value;
- a divergence-free field is left alone (to the same order);
- a uniform stream blocked by a solid block carries, after the adjustment, the same volume
  flux through every cross-section: mass is conserved, while the raw field lost the block's
  share of the flux wherever the block stood.
"""

from __future__ import annotations

import numpy as np

from coupler.wind.mass_consistent import GROUND, make_mass_consistent, node_divergence
from coupler.wind.sample import SampledWind

L = (2.0, 1.6, 1.0)  # box [0, Lx] x [0, Ly] x [0, Lz]; the bottom z = 0 is closed ground


def box_grid(n: int) -> tuple[tuple[int, ...], tuple[float, ...]]:
    """Node counts and spacings of the box with n cells along x."""
    shape = (n + 1, int(round(n * L[1] / L[0])) + 1, int(round(n * L[2] / L[0])) + 1)
    return shape, tuple(L[a] / (shape[a] - 1) for a in range(3))


def box_wind(n: int, velocity_of, mask_of=None) -> SampledWind:
    shape, spacing = box_grid(n)
    axes = [np.arange(shape[a]) * spacing[a] for a in range(3)]
    x, y, z = np.meshgrid(*axes, indexing="ij")
    fluid = np.ones(shape, dtype=np.uint8) if mask_of is None else mask_of(x, y, z)
    velocity = velocity_of(x, y, z) * fluid[..., None]
    return SampledWind(
        velocity=velocity.astype(np.float32),
        k=np.zeros(shape, dtype=np.float32),
        fluid_mask=fluid,
        origin=(0.0, 0.0, 0.0),
        spacing=spacing,
    )


def solenoidal(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Divergence-free, and tangential on the bottom (w = 0 at z = 0)."""
    a, b = np.pi / L[0], np.pi / L[1]
    u = np.sin(a * x) * np.cos(b * y) * np.cos(z)
    v = -(a / b) * np.cos(a * x) * np.sin(b * y) * np.cos(z)
    return np.stack([u, v, np.zeros_like(u)], axis=-1) + np.array([1.0, 0.0, 0.0])


def gradient_of_potential(
    x: np.ndarray, y: np.ndarray, z: np.ndarray, h: tuple[float, ...]
) -> np.ndarray:
    """∇ψ for ψ = sin(πX/Lx') sin(πY/Ly') cos(πZ/2Lz'), with X = x + hx/2 and Lx' = Lx + hx
    etc.: ψ = 0 on the grid's open faces (half a spacing beyond its outer nodes) and
    ∂ψ/∂z = 0 on its closed bottom face, so it is exactly what the adjustment must remove."""
    X, Y, Z = x + h[0] / 2, y + h[1] / 2, z + h[2] / 2
    a, b, c = np.pi / (L[0] + h[0]), np.pi / (L[1] + h[1]), np.pi / (2 * (L[2] + h[2]))
    return 0.5 * np.stack(
        [
            a * np.cos(a * X) * np.sin(b * Y) * np.cos(c * Z),
            b * np.sin(a * X) * np.cos(b * Y) * np.cos(c * Z),
            -c * np.sin(a * X) * np.sin(b * Y) * np.sin(c * Z),
        ],
        axis=-1,
    )


def error_after(n: int, with_gradient: bool) -> tuple[float, float, float]:
    """RMS error against the divergence-free field, and the RMS divergence before and after."""

    _, h = box_grid(n)

    def field(x, y, z):
        u = solenoidal(x, y, z)
        return u + gradient_of_potential(x, y, z, h) if with_gradient else u

    wind = box_wind(n, field)
    fixed, report = make_mass_consistent(wind, GROUND, tolerance=1e-10)
    axes = [np.arange(s) * h for s, h in zip(wind.shape, wind.spacing, strict=True)]
    exact = solenoidal(*np.meshgrid(*axes, indexing="ij"))
    err = float(np.sqrt(np.mean(np.sum((fixed.velocity - exact) ** 2, axis=-1))))
    return err, report.divergence_before, report.divergence_after


def test_a_gradient_is_taken_away_at_second_order() -> None:
    coarse, div0, div1 = error_after(16, with_gradient=True)
    fine, _, _ = error_after(32, with_gradient=True)
    assert div1 < 0.1 * div0, (div0, div1)
    # Halving h divides a second-order error by 4; 3 leaves room for the boundary layer of
    # nodes whose faces are one-sided.
    assert fine < coarse / 3.0, (coarse, fine)
    assert fine < 0.005, fine  # 1 % of the gradient removed (RMS about 0.5)


def test_a_divergence_free_field_is_left_alone() -> None:
    err, _, _ = error_after(32, with_gradient=False)
    # The field is of order 1; the discrete divergence of a smooth solenoidal field is O(h²),
    # and so is the change: h = 1/16 gives a few 1e-3.
    assert err < 1e-2, err


def block(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    inside = (np.abs(x - 1.0) < 0.25) & (np.abs(y - 0.8) < 0.3) & (z < 0.5)
    return (~inside).astype(np.uint8)


CHANNEL = frozenset({(1, 0), (1, 1), (2, 0), (2, 1)})  # walls all round; the ends open


def test_the_flux_through_every_cross_section_of_a_channel_is_the_same() -> None:
    """A uniform stream down a walled channel with a block in it: the raw field loses the
    block's share of the flux where the block stands, the adjusted one carries the same
    volume through every cross-section (it has nowhere else to go)."""

    def stream(x, y, z):
        return np.stack(np.broadcast_arrays(1.0, 0.0 * y, 0.0 * z), axis=-1)

    wind = box_wind(24, stream, block)
    fixed, report = make_mass_consistent(wind, CHANNEL, tolerance=1e-6)
    hy, hz = wind.spacing[1], wind.spacing[2]

    def fluxes(w: SampledWind) -> np.ndarray:
        """Volume flux through the faces between consecutive planes x = const, a face
        carrying the mean of its two fluid nodes (the adjustment's own control volumes)."""
        u, fluid = w.velocity[..., 0], w.fluid_mask.astype(bool)
        both = fluid[1:] & fluid[:-1]
        return (0.5 * (u[1:] + u[:-1]) * both).sum(axis=(1, 2)) * hy * hz

    raw, adjusted = fluxes(wind), fluxes(fixed)
    assert raw.min() < 0.9 * raw.max()  # the check has teeth
    # Solved to a residual of 1e-6, the fluxes must agree to 1e-4: what the solver leaves
    # (about 1e-5 of the raw divergence here) and float32 storage (1e-7) are far below.
    assert np.ptp(adjusted) < 1e-4 * adjusted.mean(), (adjusted.min(), adjusted.max())
    fluid = fixed.fluid_mask.astype(bool)
    after = node_divergence(fixed.velocity, fluid, wind.spacing, CHANNEL)
    assert np.sqrt(np.mean(after[fluid] ** 2)) < 0.01 * report.divergence_before
