"""Friction velocity on the snow surface and the Naaim et al. (1998) erosion law.

Friction velocity
    Each wind solve writes the ``wallShearStress`` function object (foam_case/system/controlDict,
    patches ``snow`` and ``ground``). simpleFoam and pisoFoam are incompressible, so the
    written τ_w is kinematic, τ_w/ρ_air [m²/s²], and the friction velocity is
    u* = sqrt(|τ_w|) [m/s]. :func:`read_friction` returns the wall faces of one published time
    (face centres, areas, u*). This is the wall shear's u*, not the wall function's k-based
    Cμ^¼ √k_P: the rough-wall function (z0 per face, :mod:`coupler.wind.roughness`) makes
    |τ_w| the product of that and the log law's κ U_P / ln((y_P + z0)/z0) (docs/design.md).

Erosion law
    Naaim, Naaim-Bouvet & Martinez (1998, Ann. Glaciol. 26) erosion flux, in the form used by
    Tominaga, Okaze & Mochida (2011, Building and Environment 46, "CFD modeling of snowdrift
    around a building") and written in the driftScalarDyFoam README::

        q_ero = A · ρ_air · u*² · (1 − u*t²/u*²) = A · ρ_air · (u*² − u*t²)   for u* > u*t,
        q_ero = 0                                                          otherwise,

    q_ero: mass flux leaving the bed [kg m⁻² s⁻¹]; ρ_air [kg m⁻³]; u*, u*t [m s⁻¹]. ρ_air·u*²
    is the wall shear stress [Pa], so A has units of s/m; A = 7e-4 s/m (Tominaga et al.
    2011; the driftScalarDyFoam ``snowAroundBuilding`` tutorial uses ca 7e-4, rhoAir 1,
    Uthreshold 0.15). The eroded depth over Δt is q_ero·Δt/ρ_bed (bed density ρ_bed ≈ 150
    kg m⁻³ for fresh snow). Note: driftScalarDyFoam's solver source writes the flux as
    ca·ρ_snow·u*·(1 − u*t²/u*²), a different dimension from its own README; we follow the
    published (README, Tominaga) form.

    Threshold friction velocity u*t: ≈ 0.15–0.25 m/s for fresh, loose, dry snow (Kind 1981;
    Li & Pomeroy 1997: 0.07–0.25 m/s for fresh dry snow), 0.25–1.0 m/s for old, wind-packed or
    wet snow (Li & Pomeroy 1997); Clifton et al. (2006) measured 0.27–0.69 m/s on natural
    snow covers in a wind tunnel. The ``cube`` scene uses 0.15 m/s as the driftScalarDyFoam
    tutorial; the snowProperties default is 0.2 m/s.

Usage::

    faces = read_friction(case_dir, "1")
    depth = eroded_depth(faces.u_star, props.snowfall.erosion, air_density, seconds)
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from coupler.config import Erosion
from coupler.wind.sample import foam_reader

WALL_PATCHES = ("snow", "ground")
FIELD = "wallShearStress"


@dataclass
class WallFaces:
    """Faces of the wall patches of one CFD time."""

    centres: np.ndarray  # (N, 3) face centres [m]
    areas: np.ndarray  # (N,) face areas [m²]
    u_star: np.ndarray  # (N,) friction velocity sqrt(|τ_w|) [m/s]
    patch: np.ndarray  # (N,) index into WALL_PATCHES


def read_friction(case_dir: Path, time: str, patches: tuple[str, ...] = WALL_PATCHES) -> WallFaces:
    """Face centres, areas and u* = sqrt(|τ_w|) of the wall ``patches`` at ``time``.

    Raises FileNotFoundError if the time or its ``wallShearStress`` field is missing (a wind
    solved before the function object was added to controlDict).
    """
    case_dir = Path(case_dir)
    if not (case_dir / time / FIELD).is_file():
        raise FileNotFoundError(
            f"{case_dir / time}: no {FIELD} field (the wallShearStress function object of "
            "system/controlDict writes it with each solve)"
        )
    reader = foam_reader(case_dir, time)
    reader.enable_cell_array(FIELD)
    for name in patches:
        if f"patch/{name}" in reader.patch_array_names:
            reader.enable_patch_array(f"patch/{name}")
    data = reader.read()
    centres, areas, u_star, index = [], [], [], []
    boundary = data["boundary"] if "boundary" in data.keys() else None
    for k, name in enumerate(patches):
        if boundary is None or name not in boundary.keys():
            continue
        block = boundary[name]
        if block is None or block.n_cells == 0:
            continue
        tau = np.asarray(block.cell_data[FIELD], dtype=np.float64).reshape(-1, 3)
        sized = block.compute_cell_sizes(length=False, area=True, volume=False)
        centres.append(np.asarray(block.cell_centers().points, dtype=np.float64))
        areas.append(np.asarray(sized.cell_data["Area"], dtype=np.float64))
        u_star.append(np.sqrt(np.linalg.norm(tau, axis=1)))
        index.append(np.full(len(tau), k, dtype=np.int32))
    if not centres:
        raise FileNotFoundError(f"{case_dir / time}: none of the patches {patches} has faces")
    return WallFaces(*(np.concatenate(a) for a in (centres, areas, u_star, index)))


def erosion_flux(u_star: np.ndarray, erosion: Erosion, air_density: float) -> np.ndarray:
    """Naaim et al. (1998) mass flux q = A·ρ_air·(u*² − u*t²) for u* > u*t, else 0 [kg/m²/s]."""
    u = np.asarray(u_star, dtype=np.float64)
    excess = u**2 - erosion.u_star_threshold**2
    return np.where(u > erosion.u_star_threshold, erosion.a * air_density * excess, 0.0)


def eroded_depth(
    u_star: np.ndarray, erosion: Erosion, air_density: float, seconds: float
) -> np.ndarray:
    """Bed depth eroded in ``seconds`` [m]: q·Δt/bedDensity."""
    return erosion_flux(u_star, erosion, air_density) * seconds / erosion.bed_density
