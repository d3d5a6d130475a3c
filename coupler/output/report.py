"""``snowdrift report CASE``: each roof step's simulated drift beside ASCE 7-16 and EN 1991-1-3.

Writes ``CASE/report/``: ``report.md`` (a table per step), ``report.csv`` (the same rows) and
``step_N.png`` (a cross-section of the snow and the load along it). The simulation is the last
complete stage's ``depth.vti``, its columns split by object (``objectDepth``,
:mod:`coupler.output.columns`), and the steps' profiles over them
(:mod:`coupler.output.load_table`).

Usage::

    from coupler.output.report import report_case
    paths = report_case(Path("mycase"))
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyvista as pv

from coupler.case.layout import REPORT_DIR, SNOW_DIR, atomic_path, stage_dir
from coupler.config import load_properties
from coupler.errors import RunError
from coupler.output.codes import AsceStep, EnStep, asce7_16_step, en1991_step
from coupler.output.columns import OBJECT_DEPTH
from coupler.output.files import read_stats
from coupler.output.load_table import Profile, csv_text, step_profile, undisturbed_ground
from coupler.output.loads import LoadModel, load_model
from coupler.output.roofs import STEP_GAP, Step

log = logging.getLogger("snowdrift")

REPORT_COLUMNS = ("step", "quantity", "unit", "simulated", "asce7_16", "en1991_1_3")
ASCE_7_22 = (
    "ASCE 7-22 (§7.7) computes the drift height from the winter wind parameter W2 as well; "
    "its formula is not reproduced here, so ASCE 7-22 is absent from this report."
)


@dataclass(frozen=True)
class StepReport:
    number: int
    step: Step
    profile: Profile
    asce: AsceStep
    en: EnStep

    def rows(self, model: LoadModel) -> list[dict[str, float | str]]:
        """(quantity, unit, simulated, ASCE 7-16, EN 1991-1-3); NaN where not applicable."""
        nan = math.nan
        p, a, e, st = self.profile, self.asce, self.en, self.step
        weight = model.density * model.gravity / 1000.0  # kN/m³ of the simulated snow
        sim_surcharge = weight * p.drift_height
        table = [
            ("step height h", "m", st.height, st.height, st.height),
            ("upper roof length l_u (b1)", "m", st.upper_length, st.upper_length, st.upper_length),
            ("lower roof length (b2)", "m", st.lower_length, st.lower_length, st.lower_length),
            ("snow unit weight", "kN/m³", weight, a.density, nan),
            ("undrifted load on the lower roof", "kPa", weight * p.base_depth, a.flat_load,
             e.flat_load),
            ("peak load at the step", "kPa", p.peak_load, a.peak_load, e.peak_load),
            ("peak μ at the step", "", p.peak_load / model.reference_load,
             a.peak_load / model.reference_load, e.mu_2),
            ("drift surcharge", "kPa", sim_surcharge, a.surcharge, e.peak_load - e.flat_load),
            ("drift height", "m", p.drift_height, a.drift_height, nan),
            ("drift length", "m", p.drift_length, a.width, e.drift_length),
            ("ASCE leeward h_d (l_u)", "m", nan, a.leeward, nan),
            ("ASCE windward 0.75 h_d (lower roof)", "m", nan, a.windward, nan),
            ("simulated / code surcharge", "", nan, _ratio(sim_surcharge, a.surcharge),
             _ratio(sim_surcharge, e.peak_load - e.flat_load)),
        ]  # fmt: skip
        return [dict(zip(REPORT_COLUMNS, (self.number, *row), strict=True)) for row in table]


def _ratio(a: float, b: float) -> float:
    return a / b if b > 0 else math.nan


def step_reports(raster: pv.ImageData, model: LoadModel) -> list[StepReport]:
    out = []
    ce, ct, i_s = model.factors
    for k, step in enumerate(model.steps, start=1):
        asce = asce7_16_step(
            step.upper_length, step.lower_length, step.height, model.ground_load, ce, ct, i_s
        )
        en = en1991_step(
            step.upper_length, step.lower_length, step.height, model.ground_load, ce, ct
        )
        out.append(StepReport(k, step, step_profile(raster, model, step), asce, en))
    return out


def plot_step(report: StepReport, model: LoadModel, out: Path) -> Path:
    """Cross-section perpendicular to the step: roofs and snow (top), load along it (bottom)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    st, p = report.step, report.profile
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    upper, lower = p.s < 0, p.s > 0
    top.fill_between([-st.upper_length, 0], 0, st.upper.height, color="#8c8c8c", label="roofs")
    top.fill_between([0, st.lower_length], 0, st.lower.height, color="#8c8c8c")
    for side, z in ((upper, st.upper.height), (lower, st.lower.height)):
        top.plot(p.s[side], z + p.depth[side], color="#1f77b4")
    top.plot([], [], color="#1f77b4", label="simulated snow surface")
    top.set_ylabel("height [m]")
    top.set_ylim(0, st.upper.height + max(1.0, float(np.nanmax(p.depth, initial=0.0)) * 2))
    top.legend(loc="upper right")
    top.set_title(
        f"step {report.number}: {st.upper.object} (h {st.upper.height:.2f} m) → "
        f"{st.lower.object} (h {st.lower.height:.2f} m)"
    )
    s = np.linspace(0.0, st.lower_length, 200)
    bottom.plot(p.s[lower], p.load[lower], color="#1f77b4", label="simulated")
    bottom.plot(p.s[upper], p.load[upper], color="#1f77b4")
    bottom.plot(s, [report.asce.load_at(x) for x in s], "--", color="#d62728", label="ASCE 7-16")
    bottom.plot(s, [report.en.load_at(x) for x in s], ":", color="#2ca02c", label="EN 1991-1-3")
    bottom.axhline(model.ground_load, color="k", lw=0.7, label="ground load p_g")
    bottom.set_xlabel("distance from the step into the lower roof [m]")
    bottom.set_ylabel("snow load [kPa]")
    bottom.legend(loc="upper right")
    fig.tight_layout()
    with atomic_path(out) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return out


def _fmt(value: float | str) -> str:
    if isinstance(value, str):
        return value
    return "—" if math.isnan(value) else f"{value:.3g}"


def markdown(case: str, stage: int, model: LoadModel, reports: list[StepReport], ground: tuple[
    float, float]) -> str:  # fmt: skip
    ce, ct, i_s = model.factors
    lines = [
        f"# Snow loads at the roof steps of {case} (stage {stage})",
        "",
        f"Snow density {model.density:g} kg/m³ (load = ρ g depth); ground snow load "
        f"p_g = s_k = {model.ground_load:.3g} kPa; C_e {ce:g}, C_t {ct:g}, I_s {i_s:g}.",
        f"Simulated undisturbed ground load: {_fmt(ground[0])} kPa over {ground[1]:.3g} m² "
        f"(code p_g {model.ground_load:.3g} kPa).",
        "",
        ASCE_7_22,
        "",
    ]
    if not reports:
        lines.append("No roof step found (roofs closer than the gap with heights > 0.5 m apart).")
    for r in reports:
        lines += [
            f"## Step {r.number}: {r.step.upper.object} → {r.step.lower.object}",
            "",
            "| quantity | unit | simulated | ASCE 7-16 §7.7 | EN 1991-1-3 §5.3.6 |",
            "|---|---|---|---|---|",
        ]
        for row in r.rows(model):
            cells = [row["quantity"], row["unit"], row["simulated"], row["asce7_16"]]
            cells.append(row["en1991_1_3"])
            lines.append("| " + " | ".join(_fmt(c) for c in cells) + " |")
        if not r.asce.required:
            lines += ["", "ASCE 7-16: h_c/h_b < 0.2, no drift load is required at this step."]
        lines += ["", f"![cross-section of step {r.number}](step_{r.number}.png)", ""]
    return "\n".join(lines) + "\n"


def report_case(case_dir: Path, gap: float = STEP_GAP) -> list[Path]:
    """Write CASE/report/{report.md, report.csv, step_N.png} for the last complete stage."""
    case_dir = Path(case_dir)
    stats = read_stats(case_dir / SNOW_DIR)
    if not stats or not stats["stages"]:
        raise FileNotFoundError(f"{case_dir / SNOW_DIR}: no complete stage; run the case first")
    stage = stats["stages"][-1]["stage"]
    path = stage_dir(case_dir, stage) / "depth.vti"
    raster = pv.read(path)
    if OBJECT_DEPTH not in raster.point_data:
        raise RunError(
            f"{path}: no point data {OBJECT_DEPTH!r} (written by an older version); "
            f"rerun with `snowdrift clean {case_dir}` and `snowdrift run {case_dir}`"
        )
    props = load_properties(case_dir)
    model = load_model(case_dir, props, gap)
    reports = step_reports(raster, model)
    ground = undisturbed_ground(raster, model)
    out_dir = case_dir / REPORT_DIR
    out_dir.mkdir(exist_ok=True)
    written = []
    for r in reports:
        written.append(plot_step(r, model, out_dir / f"step_{r.number}.png"))
    rows = [row for r in reports for row in r.rows(model)]
    for name, text in (
        ("report.csv", csv_text(rows, REPORT_COLUMNS)),
        ("report.md", markdown(case_dir.name, stage, model, reports, ground)),
    ):
        with atomic_path(out_dir / name) as tmp:
            tmp.write_text(text)
        written.append(out_dir / name)
    if not reports:
        log.warning("%s: no roof step found", case_dir)
    for p in written:
        log.info("wrote %s", p)
    return written
