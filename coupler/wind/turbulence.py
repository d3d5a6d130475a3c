"""The RAS model of the wind solve (``wind.turbulenceModel``).

Standard k-ε (the default, with Hargreaves & Wright's σ_ε = 1.17 so the ABL inlet profile
stays in equilibrium) over-produces k where the flow impinges on a wall (the stagnation-point
anomaly, Durbin 1996), and with wall functions τ_w follows k: u* on the ground in front of a
windward face reads too high. realizableKE (Shih et al. 1995) and RNGkEpsilon (Yakhot et al.
1992) limit that production; they keep the same k and ε fields and wall functions, so the
case's boundary conditions are unchanged. Their coefficients are OpenFOAM's defaults.
"""

from __future__ import annotations

from pathlib import Path

from foamlib import FoamFile

TURBULENCE_MODELS = ("kEpsilon", "realizableKE", "RNGkEpsilon")


def set_turbulence_model(case: Path, model: str) -> None:
    """Write ``model`` as the RAS model of ``case``/constant/turbulenceProperties."""
    if model not in TURBULENCE_MODELS:
        raise ValueError(f"wind.turbulenceModel: {model!r} is not one of {TURBULENCE_MODELS}")
    properties = FoamFile(Path(case) / "constant" / "turbulenceProperties")
    with properties:
        properties["RAS", "RASModel"] = model
