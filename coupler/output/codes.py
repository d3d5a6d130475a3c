"""Roof-step drift loads of the design codes, for the report beside the simulated drift.

- ASCE 7-16 §7.7 (drifts on lower roofs, Fig. 7.6-1 for h_d), in US units inside: the
  formula is empirical in ft and psf, so inputs are converted there and results back to SI.
- EN 1991-1-3:2003 §5.3.6 (roofs abutting and close to taller construction works), with the
  recommended values of its notes (0.8 ≤ μ_w ≤ 4, 5 m ≤ l_s ≤ 15 m).

ASCE 7-22 changed the drift height to depend on a winter wind parameter W2 (§7.6.1); its exact
formula is not reproduced here, so it is absent from the report.

Usage::

    asce = asce7_16_step(upper_length=10.0, lower_length=12.0, step_height=3.0, ground_load=1.0)
    en = en1991_step(upper_length=10.0, lower_length=12.0, step_height=3.0, ground_load=1.0)
    asce.drift_height, asce.surcharge, en.mu_w, en.drift_length
"""

from __future__ import annotations

from dataclasses import dataclass

FT = 0.3048  # m
PSF = 0.04788026  # kPa
PCF = 0.1570875  # kN/m³ (1 lbf/ft³)
EN_SNOW_WEIGHT = 2.0  # kN/m³, EN 1991-1-3 §5.3.6(1) note 1: γ of the drift check μ_w ≤ γh/s_k


def asce_density(ground_load_psf: float) -> float:
    """Snow density γ [pcf], ASCE 7-16 Eq. (7.7-1): 0.13 p_g + 14 ≤ 30."""
    return min(0.13 * ground_load_psf + 14.0, 30.0)


def asce_drift_height(fetch_ft: float, ground_load_psf: float) -> float:
    """Drift height h_d [ft] of ASCE 7-16 Fig. 7.6-1: 0.43 l_u^(1/3) (p_g + 10)^(1/4) − 1.5,
    with l_u at least 20 ft (the figure's note)."""
    fetch_ft = max(fetch_ft, 20.0)
    return 0.43 * fetch_ft ** (1.0 / 3.0) * (ground_load_psf + 10.0) ** 0.25 - 1.5


@dataclass(frozen=True)
class AsceStep:
    """ASCE 7-16 §7.7.1 at one roof step, SI units (m, kPa, kN/m³)."""

    density: float  # γ
    flat_load: float  # p_f = 0.7 C_e C_t I_s p_g, the balanced load on the lower roof
    balanced_height: float  # h_b = p_f / γ
    clear_height: float  # h_c = h_r − h_b
    leeward: float  # h_d from the upper roof's length
    windward: float  # 0.75 h_d from the lower roof's length
    drift_height: float  # the larger of the two, at most h_c
    width: float  # w = 4 h_d, or 4 h_d²/h_c ≤ 8 h_c when h_d > h_c
    required: bool  # False when h_c / h_b < 0.2 (no drift load required)

    @property
    def surcharge(self) -> float:
        """Peak drift surcharge p_d = γ h_d [kPa] at the step."""
        return self.density * self.drift_height

    @property
    def peak_load(self) -> float:
        """Total load at the step, p_f + p_d [kPa]."""
        return self.flat_load + self.surcharge

    def load_at(self, s: float) -> float:
        """Balanced plus drift load [kPa] at distance ``s`` from the step: the triangle
        p_d (1 − s/w) on p_f (ASCE 7-16 Fig. 7.7-1)."""
        if self.width <= 0:
            return self.flat_load
        return self.flat_load + self.surcharge * max(1.0 - s / self.width, 0.0)


def asce7_16_step(
    upper_length: float,
    lower_length: float,
    step_height: float,
    ground_load: float,
    exposure: float = 1.0,
    thermal: float = 1.0,
    importance: float = 1.0,
) -> AsceStep:
    """ASCE 7-16 §7.7.1 drift on the lower roof of a step: lengths and step height h_r [m],
    ground snow load p_g [kPa]; the larger of the leeward and windward drifts governs."""
    pg = ground_load / PSF
    gamma = asce_density(pg)  # pcf
    pf = 0.7 * exposure * thermal * importance * pg
    hb = pf / gamma  # ft
    hc = step_height / FT - hb
    leeward = asce_drift_height(upper_length / FT, pg)
    windward = 0.75 * asce_drift_height(lower_length / FT, pg)
    hd = max(leeward, windward)
    if hd <= hc:
        width = 4.0 * hd
    else:  # the drift fills the step: height h_c, width from the same area
        width = min(4.0 * hd**2 / hc, 8.0 * hc) if hc > 0 else 0.0
        hd = max(hc, 0.0)
    return AsceStep(
        density=gamma * PCF,
        flat_load=pf * PSF,
        balanced_height=hb * FT,
        clear_height=hc * FT,
        leeward=leeward * FT,
        windward=windward * FT,
        drift_height=hd * FT,
        width=width * FT,
        required=hb > 0 and hc / hb >= 0.2,
    )


@dataclass(frozen=True)
class EnStep:
    """EN 1991-1-3 §5.3.6 at one roof step, SI units."""

    mu_1: float  # undrifted, 0.8 (flat lower roof)
    mu_w: float  # drift by wind, (b1 + b2)/2h ≤ γh/s_k, then within [0.8, 4]
    mu_s: float  # sliding from the upper roof: 0 for an upper roof of slope ≤ 15°
    drift_length: float  # l_s = 2h within [5, 15] m
    ground_load: float  # s_k [kPa]
    factor: float = 1.0  # C_e C_t

    @property
    def mu_2(self) -> float:
        return self.mu_s + self.mu_w

    @property
    def peak_load(self) -> float:
        """Load at the step, s = μ_2 C_e C_t s_k [kPa], eq. (5.1)."""
        return self.mu_2 * self.factor * self.ground_load

    @property
    def flat_load(self) -> float:
        """Undrifted load on the lower roof, μ_1 C_e C_t s_k [kPa]."""
        return self.mu_1 * self.factor * self.ground_load

    def load_at(self, s: float) -> float:
        """Drifted load [kPa] at distance ``s`` from the step: μ_2 falling linearly to μ_1
        over l_s (EN 1991-1-3 Fig. 5.7)."""
        f = min(max(s / self.drift_length, 0.0), 1.0)
        return (self.mu_2 + (self.mu_1 - self.mu_2) * f) * self.factor * self.ground_load


def en1991_step(
    upper_length: float,
    lower_length: float,
    step_height: float,
    ground_load: float,
    exposure: float = 1.0,
    thermal: float = 1.0,
) -> EnStep:
    """EN 1991-1-3 §5.3.6(1), eqs. (5.8)–(5.9): b1, b2, h [m], s_k [kPa]; flat upper roof."""
    h = step_height
    # The cap by the snow the step can hold first, then the recommended range of note 1.
    mu_w = min((upper_length + lower_length) / (2.0 * h), EN_SNOW_WEIGHT * h / ground_load)
    mu_w = min(max(mu_w, 0.8), 4.0)
    return EnStep(
        mu_1=0.8,
        mu_w=mu_w,
        mu_s=0.0,
        drift_length=min(max(2.0 * h, 5.0), 15.0),
        ground_load=ground_load,
        factor=exposure * thermal,
    )
