"""The neutral atmospheric boundary layer of the inlet (Richards & Hoxey 1993).

The log law ``U(z) = u*/κ ln((z + z0)/z0)``, with u* set by the reference speed at the
reference height, gives the inlet profile, the initial fields of a first solve and the
turbulence of the inlet: ``k = u*²/sqrt(Cμ)``, ``ε = u*³/(κ (z + z0))``. κ and Cμ are those of
``0.orig/include/ABLConditions`` and the wall functions.

Usage::

    u_star = friction_velocity(wind)
    speed = log_law(wind, height)               # [m/s] at heights above the ground
    write_abl(case / "0.orig" / "include", wind, ground_z)
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Protocol

import numpy as np
from foamlib import FoamFieldFile, FoamFile

KAPPA = 0.41  # as in 0.orig/include/ABLConditions and the wall functions
CMU = 0.09


class ProfileLike(Protocol):
    """What the log law reads from ``coupler.config.Wind``."""

    speed: float
    direction: tuple[float, float, float]
    reference_height: float
    roughness: float


def friction_velocity(wind: ProfileLike) -> float:
    """u* [m/s] of the log law through ``wind.speed`` at ``wind.reference_height``."""
    z0 = wind.roughness
    return KAPPA * wind.speed / math.log((wind.reference_height + z0) / z0)


def log_law(wind: ProfileLike, height: np.ndarray) -> np.ndarray:
    """Speed of the inlet profile ``u*/κ ln((z + z0)/z0)`` at ``height`` above the ground."""
    z0 = wind.roughness
    return friction_velocity(wind) / KAPPA * np.log((np.asarray(height, dtype=float) + z0) / z0)


def horizontal_direction(direction: tuple[float, float, float]) -> np.ndarray:
    """Unit horizontal wind direction; z is up and ignored."""
    d = np.array([direction[0], direction[1], 0.0], dtype=float)
    norm = float(np.linalg.norm(d))
    if norm == 0.0:
        raise ValueError(f"wind.direction {tuple(direction)} has no horizontal component")
    return d / norm


def write_abl(include: Path, wind: ProfileLike, ground_z: float) -> None:
    """ABLConditions and initialConditions of ``include`` from the wind; the profile starts
    at ``ground_z``, the wall it is attached to (the blockMesh bottom)."""
    d = horizontal_direction(wind.direction)
    z0 = wind.roughness
    u_star = friction_velocity(wind)
    abl = FoamFile(include / "ABLConditions")
    with abl:
        abl["Uref"] = float(wind.speed)
        abl["Zref"] = float(wind.reference_height)
        abl["flowDir"] = [float(d[0]), float(d[1]), 0.0]
        abl["z0Value"] = float(z0)
        abl["zGroundValue"] = float(ground_z)
    init = FoamFile(include / "initialConditions")
    with init:
        init["flowVelocity"] = [float(wind.speed * d[0]), float(wind.speed * d[1]), 0.0]
        init["turbulentKE"] = float(u_star**2 / math.sqrt(CMU))
        init["turbulentEpsilon"] = float(u_star**3 / (KAPPA * (wind.reference_height + z0)))


def initialise_log_law(work: Path, wind: ProfileLike, ground_z: float, centres: np.ndarray) -> None:
    """Start from the inlet profile everywhere (U and ε of ``work/0``), not a uniform field;
    ``centres`` are the mesh's cell centres (``writeCellCentres``)."""
    zero = work / "0"
    height = np.maximum(np.asarray(centres, dtype=float)[:, 2] - ground_z, 0.0)
    speed = log_law(wind, height)
    d = horizontal_direction(wind.direction)
    with FoamFieldFile(zero / "U") as u:
        u.internal_field = np.outer(speed, d)
    with FoamFieldFile(zero / "epsilon") as eps:
        eps.internal_field = friction_velocity(wind) ** 3 / (KAPPA * (height + wind.roughness))
