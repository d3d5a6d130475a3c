"""Roof-step drift formulas of ASCE 7-16 §7.7 and EN 1991-1-3 §5.3.6 against worked examples.

The expected values are computed by hand here from the codes' equations; where a published
example exists its rounded figures are checked too (tolerance: its rounding).
"""

import math

import pytest

from coupler.output.codes import (
    FT,
    PCF,
    PSF,
    asce7_16_step,
    asce_density,
    asce_drift_height,
    en1991_step,
)


def test_asce_leeward_drift_published_example():
    # SK&A Structural Engineers, "Snow drift loads: ASCE 7-16 vs 7-22" (roof step in
    # Washington DC): p_g = 25 psf, l_u = 40 ft, step 4 ft, lower roof 30 ft, C_e = C_t = I_s = 1.
    # By hand: 40^(1/3) = 3.419952, 35^(1/4) = 2.432299, h_d = 0.43·3.419952·2.432299 − 1.5.
    hd_ft = 0.43 * 3.419952 * 2.432299 - 1.5  # 2.0769 ft; the example rounds to 2.08 ft
    step = asce7_16_step(40 * FT, 30 * FT, 4 * FT, 25 * PSF)
    assert step.leeward / FT == pytest.approx(hd_ft, abs=1e-5)
    assert step.leeward / FT == pytest.approx(2.08, abs=0.005)
    assert step.density / PCF == pytest.approx(17.25, abs=1e-9)  # 0.13·25 + 14
    assert step.flat_load / PSF == pytest.approx(17.5, abs=1e-9)  # 0.7·25
    # Windward: 0.75 h_d with the lower roof's 30 ft, 30^(1/3) = 3.107233.
    assert step.windward / FT == pytest.approx(0.75 * (0.43 * 3.107233 * 2.432299 - 1.5), abs=1e-5)
    assert step.drift_height == step.leeward  # leeward governs, below h_c = 4 − 17.5/17.25
    assert step.width / FT == pytest.approx(4 * hd_ft, abs=1e-4)
    # The example's p_d ≈ 35.8 psf and peak 53.3 psf (rounded to 0.1 psf).
    assert step.surcharge / PSF == pytest.approx(35.8, abs=0.06)
    assert step.peak_load / PSF == pytest.approx(53.3, abs=0.06)
    assert step.required


def test_asce_drift_fills_the_step():
    # p_g = 25 psf, l_u = 200 ft, h_r = 4 ft: h_d = 0.43·5.848035·2.432299 − 1.5 = 4.6166 ft
    # exceeds h_c = 4 − 17.5/17.25 = 2.98551 ft, so h_d → h_c and w = 4 h_d²/h_c ≤ 8 h_c.
    hd = 0.43 * 5.848035 * 2.432299 - 1.5
    hc = 4.0 - 17.5 / 17.25
    step = asce7_16_step(200 * FT, 30 * FT, 4 * FT, 25 * PSF)
    assert step.clear_height / FT == pytest.approx(hc, rel=1e-9)
    assert step.drift_height / FT == pytest.approx(hc, rel=1e-9)
    assert 4 * hd**2 / hc > 8 * hc  # 28.6 ft > 23.9 ft: the cap applies
    assert step.width / FT == pytest.approx(8 * hc, rel=1e-9)


def test_asce_density_cap_and_short_fetch():
    assert asce_density(150.0) == 30.0  # 0.13·150 + 14 = 33.5 > 30 pcf
    assert asce_density(50.0) == pytest.approx(20.5)
    # Fig. 7.6-1: l_u below 20 ft is taken as 20 ft.
    assert asce_drift_height(5.0, 30.0) == asce_drift_height(20.0, 30.0)
    expected = 0.43 * 20 ** (1 / 3) * 40**0.25 - 1.5
    assert asce_drift_height(20.0, 30.0) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize(("h", "ls"), [(3.0, 6.0), (4.25, 8.5)])
def test_en_abutting_published_example(h, ls):
    # "Single-storey steel buildings, Part 3: Actions" (Steel Buildings in Europe), Appendix A
    # worked example §3.3: b1 = 10 m, b2 = 40 m, s_k = 0.65 kN/m², h = 3 m at the ridge and
    # 4.25 m at the eaves: μ_w = 50/2h = 8.3 and 5.9 < γh/s_k = 9.2 and 13.1, capped at 4,
    # s = 4·0.65 = 2.60 kN/m²; l_s = 2h = 6.00 and 8.50 m.
    step = en1991_step(10.0, 40.0, h, 0.65)
    assert (10 + 40) / (2 * h) > 4 and 2 * h / 0.65 > 4
    assert step.mu_w == 4.0
    assert step.peak_load == pytest.approx(2.60, abs=1e-12)
    assert step.drift_length == pytest.approx(ls, abs=1e-12)
    assert step.mu_1 == 0.8


def test_en_caps_and_ranges():
    # μ_w = (10 + 10)/(2·2) = 5 > γh/s_k = 2·2/2 = 2: the snow the step can hold governs.
    assert en1991_step(10.0, 10.0, 2.0, 2.0).mu_w == pytest.approx(2.0)
    # μ_w = 2/10 = 0.2 is raised to 0.8; l_s = 2·5 = 10 m inside [5, 15].
    low = en1991_step(1.0, 1.0, 5.0, 1.0)
    assert low.mu_w == 0.8 and low.drift_length == 10.0
    assert en1991_step(10.0, 10.0, 1.0, 1.0).drift_length == 5.0  # 2 m → 5 m
    assert en1991_step(10.0, 10.0, 9.0, 1.0).drift_length == 15.0  # 18 m → 15 m


def test_units():
    assert FT == 0.3048
    assert PSF == pytest.approx(0.45359237 * 9.80665 / FT**2 / 1000, rel=1e-6)
    assert PCF == pytest.approx(0.45359237 * 9.80665 / FT**3 / 1000, rel=1e-6)
    gamma = asce7_16_step(12.0, 12.0, 3.0, 1.0).density  # p_g = 1 kPa = 20.9 psf
    assert math.isclose(gamma, (0.13 / PSF + 14) * PCF)
