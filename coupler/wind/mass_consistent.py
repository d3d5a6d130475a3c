"""Make a sampled wind mass-consistent: the nearest divergence-free field on the grid.

The solver's velocity is divergence-free as fluxes through its cell faces, not as values
interpolated between cell centres. Interpolated, it gains a spurious divergence wherever
the cells change: in the wall-adjacent cells, which ramp the velocity linearly to the wall
over their own height, and above all where two refinement levels meet on the ground, where
the ramp's height halves. Measured on the shipped ``houses`` scene, the divergence within
2 m of the ground reaches 0.3–0.6 1/s at such an interface, against 0.02–0.09 1/s on the
open ground. Snow falling through a divergent wind thins out (its concentration obeys
dc/dt = −c ∇·u), and the open ground's snow depth steps down by a quarter where the mesh
refines.

The correction is the variational adjustment of the diagnostic wind models (Sherman 1978,
"A mass-consistent model for wind fields over complex terrain", J. Appl. Meteor. 17): the
field u0 is replaced by u = u0 + ∇λ, the smallest change that makes it divergence-free, with
the Lagrange multiplier λ from

    ∇²λ = −∇·u0,   λ = 0 on the open faces of the grid (flow passes),
                   ∂λ/∂n = 0 on solids and on the ground (no flow through them).

The grid's outer faces lie half a spacing beyond its outermost nodes.

It is discretised on the grid's own nodes as control volumes: a face between two fluid nodes
carries the mean of their velocities, a face onto a solid node none. The node velocities take
the mean of their two faces' corrections, so the divergence of that mean is what must vanish:
GMRES solves for it, preconditioned by an algebraic-multigrid cycle (PyAMG) of the 7-point
Laplacian.

Usage::

    from coupler.wind.mass_consistent import GROUND, make_mass_consistent, node_divergence

    wind = sample_wind(case_dir, time, origin, spacing, shape)
    fixed, report = make_mass_consistent(wind, GROUND)
    report.divergence_before, report.divergence_after   # RMS over fluid nodes [1/s]
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
import pyamg
import scipy.sparse as sparse
from scipy.sparse import linalg

if TYPE_CHECKING:  # the sampler calls this module
    from coupler.wind.sample import SampledWind

Closed = frozenset[tuple[int, int]]
GROUND: Closed = frozenset({(2, 0)})  # the grid's bottom face (axis z, low side) is ground


@dataclass(frozen=True)
class ProjectionReport:
    """How far the field was from mass-consistent, and how far it is now."""

    divergence_before: float  # RMS over fluid nodes of the control-volume divergence [1/s]
    divergence_after: float
    largest_change: float  # the largest change of a node's speed [m/s]
    iterations: int  # of the Krylov solver


def _plane(axis: int, index: int) -> tuple[slice | int, ...]:
    out: list[slice | int] = [slice(None)] * 3
    out[axis] = index
    return tuple(out)


def _pair(axis: int) -> tuple[tuple[slice, ...], tuple[slice, ...]]:
    """Index of the low and of the high node of every face along ``axis``."""
    lo = [slice(None)] * 3
    hi = [slice(None)] * 3
    lo[axis], hi[axis] = slice(None, -1), slice(1, None)
    return tuple(lo), tuple(hi)


class _Stencil:
    """The grid's control volumes: which faces are open, and the divergence and gradient
    they define."""

    def __init__(self, fluid: np.ndarray, spacing: tuple[float, ...], closed: Closed) -> None:
        self.fluid = fluid
        self.spacing = spacing
        # Faces between two fluid nodes, per axis (as 0/1 factors).
        self.open = [(fluid[_pair(a)[0]] & fluid[_pair(a)[1]]).astype(np.float64) for a in range(3)]
        # The grid's outer faces that pass flow: (axis, outer plane, the plane inside it).
        self.edges = [
            (a, _plane(a, 0 if side == 0 else -1), _plane(a, 1 if side == 0 else -2), side)
            for a in range(3)
            for side in (0, 1)
            if (a, side) not in closed
        ]

    def divergence(self, velocity: np.ndarray) -> np.ndarray:
        """Net outflow per volume of each node's control volume [1/s] (0 off the fluid):
        faces between fluid nodes carry the mean of the two velocities, faces onto solids
        nothing, the grid's open faces the velocity extrapolated from the two nodes inside."""
        div = np.zeros(self.fluid.shape)
        for axis in range(3):
            u = velocity[..., axis]
            lo, hi = _pair(axis)
            face = (u[lo] + u[hi]) * (0.5 / self.spacing[axis]) * self.open[axis]
            div[lo] += face
            div[hi] -= face
        for axis, outer, inner, side in self.edges:
            u = velocity[..., axis]
            sign = 1.0 if side == 1 else -1.0
            div[outer] += sign * (1.5 * u[outer] - 0.5 * u[inner]) / self.spacing[axis]
        div *= self.fluid
        return div

    def gradient(self, lam: np.ndarray) -> np.ndarray:
        """∇λ at the nodes: per axis the mean of the node's two faces' differences, λ = 0 on
        the grid's open faces (half a spacing out) and no difference across a closed face."""
        out = np.zeros((*self.fluid.shape, 3))
        for axis in range(3):
            lo, hi = _pair(axis)
            face = (lam[hi] - lam[lo]) * (0.5 / self.spacing[axis]) * self.open[axis]
            comp = out[..., axis]
            comp[lo] += face
            comp[hi] += face
        for axis, outer, _, side in self.edges:
            sign = -1.0 if side == 1 else 1.0
            out[..., axis][outer] += sign * lam[outer] / self.spacing[axis]  # ½ · λ / (h/2)
        out *= self.fluid[..., None]
        return out

    def laplacian(self) -> sparse.csr_matrix:
        """−∇² on the fluid nodes (symmetric positive definite), in the order of
        ``fluid.nonzero()``."""
        fluid = self.fluid
        ids = -np.ones(fluid.shape, dtype=np.int64)
        n = int(fluid.sum())
        ids[fluid] = np.arange(n)
        diagonal = np.zeros(n)
        rows, cols, vals = [], [], []
        for axis in range(3):
            weight = 1.0 / self.spacing[axis] ** 2
            lo, hi = _pair(axis)
            open_ = self.open[axis] > 0
            a, b = ids[lo][open_], ids[hi][open_]
            rows += [a, b]
            cols += [b, a]
            vals += [np.full(len(a), -weight)] * 2
            np.add.at(diagonal, a, weight)
            np.add.at(diagonal, b, weight)
        for axis, outer, _, _ in self.edges:
            edge = ids[outer][fluid[outer]]
            diagonal[edge] += 2.0 / self.spacing[axis] ** 2  # λ = 0 half a spacing out
        rows.append(np.arange(n))
        cols.append(np.arange(n))
        vals.append(diagonal)
        return sparse.csr_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
        )


def node_divergence(
    velocity: np.ndarray, fluid: np.ndarray, spacing: tuple[float, ...], closed: Closed
) -> np.ndarray:
    """Net outflow per volume of each node's control volume [1/s], 0 off the fluid
    (:meth:`_Stencil.divergence`)."""
    stencil = _Stencil(fluid.astype(bool), tuple(spacing), closed)
    return stencil.divergence(np.asarray(velocity, dtype=np.float64))


def make_mass_consistent(
    wind: SampledWind, closed: Closed, tolerance: float = 1e-3, max_iterations: int = 60
) -> tuple[SampledWind, ProjectionReport]:
    """``wind`` with the least change that removes its divergence (module docstring).

    ``closed``: the grid's faces no flow passes, as (axis, side) with side 0 the low face
    (:data:`GROUND` when the grid stands on the ground); the others pass flow. k and the fluid
    mask are kept. ``tolerance``: GMRES's relative residual (preconditioned); 1e-3 leaves
    about 1/20 of the raw divergence on the shipped scenes, 1e-10 round-off.
    """
    if min(wind.shape) < 2:
        raise ValueError(f"a grid of {wind.shape} nodes: a divergence needs two nodes an axis")
    fluid = wind.fluid_mask.astype(bool)
    stencil = _Stencil(fluid, tuple(float(s) for s in wind.spacing), closed)
    velocity = wind.velocity.astype(np.float64)
    div = stencil.divergence(velocity)
    before = float(np.sqrt(np.mean(div[fluid] ** 2))) if fluid.any() else 0.0
    if before == 0.0:
        return wind, ProjectionReport(before, before, 0.0, 0)
    n = int(fluid.sum())

    def correction(mu: np.ndarray) -> np.ndarray:
        lam = np.zeros(fluid.shape)
        lam[fluid] = mu
        return stencil.gradient(lam)

    def minus_divergence_of_correction(mu: np.ndarray) -> np.ndarray:
        return -stencil.divergence(correction(mu))[fluid]

    # The node velocities average their faces' corrections, so the exact operator is the
    # divergence of that average; the compact Laplacian's multigrid cycle preconditions it.
    # Classical (Ruge-Stuben) multigrid: its setup draws nothing at random, unlike smoothed
    # aggregation's spectral estimate, so a wind is adjusted the same way bit for bit.
    multigrid = pyamg.ruge_stuben_solver(stencil.laplacian())
    iterations = [0]

    def count(_: np.ndarray) -> None:
        iterations[0] += 1

    mu, _info = linalg.gmres(
        linalg.LinearOperator((n, n), matvec=minus_divergence_of_correction),
        div[fluid],
        M=multigrid.aspreconditioner(),
        rtol=tolerance,
        atol=0.0,
        restart=max_iterations,
        maxiter=1,
        callback=count,
        callback_type="pr_norm",
    )
    velocity += correction(mu)
    div = stencil.divergence(velocity)
    after = float(np.sqrt(np.mean(div[fluid] ** 2)))
    change = float(np.max(np.linalg.norm(velocity - wind.velocity, axis=-1)))
    fixed = replace(wind, velocity=velocity.astype(np.float32))
    return fixed, ProjectionReport(before, after, change, iterations[0])
