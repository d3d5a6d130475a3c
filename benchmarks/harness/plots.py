"""Run time against error, one panel per sweep, the Pareto front marked."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from benchmarks.harness import RESULTS, ROOT
from benchmarks.harness.metrics import pareto_front


def plot_sweep(
    name: str,
    quick: bool,
    panels: list[dict[str, Any]],
    title: str,
) -> Path:
    """One PNG, one panel per sweep: seconds (x, log) against error (y, log), every setting
    labelled, the Pareto front joined and ringed. A panel is a dict with ``rows`` (each with
    ``seconds``, ``error``, ``label``), ``xlabel``/``ylabel``/``title`` and optional
    ``floor`` (a horizontal line, e.g. the seed-to-seed noise) and ``reference`` (label of
    the run the errors are measured against, drawn at the bottom edge)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ncols = min(len(panels), 3 if len(panels) != 4 else 2)
    nrows = -(-len(panels) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(5.2 * ncols, 4.0 * nrows), squeeze=False)
    for ax in axes.ravel()[len(panels) :]:
        ax.set_visible(False)
    for ax, panel in zip(axes.ravel(), panels, strict=False):
        rows = [r for r in panel["rows"] if r.get("error") is not None]
        measured = [r for r in rows if r["error"] > 0]
        secs = [r["seconds"] for r in measured]
        errs = [r["error"] for r in measured]
        ax.scatter(secs, errs, color="tab:blue", zorder=3)
        for r in measured:
            ax.annotate(
                r["label"],
                (r["seconds"], r["error"]),
                textcoords="offset points",
                xytext=(4, 4),
                fontsize=7,
            )
        front = [measured[i] for i in pareto_front(secs, errs)]
        if front:
            ax.plot(
                [r["seconds"] for r in front],
                [r["error"] for r in front],
                "-",
                color="tab:red",
                lw=1.2,
                zorder=2,
                label="Pareto front",
            )
            ax.scatter(
                [r["seconds"] for r in front],
                [r["error"] for r in front],
                s=120,
                facecolors="none",
                edgecolors="tab:red",
                zorder=4,
            )
        if panel.get("floor"):
            ax.axhline(
                panel["floor"],
                color="gray",
                ls="--",
                lw=1,
                label=panel.get("floor_label", "seed-to-seed noise"),
            )
        for r in rows:
            if r["error"] == 0:  # the reference itself
                ax.axvline(r["seconds"], color="tab:green", ls=":", lw=1)
                ax.annotate(
                    f"reference: {r['label']}",
                    (r["seconds"], 0.02),
                    xycoords=("data", "axes fraction"),
                    fontsize=7,
                    color="tab:green",
                    rotation=90,
                    ha="right",
                )
        xs_all = [r["seconds"] for r in rows]
        if xs_all and max(xs_all) > 4 * min(xs_all):
            ax.set_xscale("log")
        if errs and max(errs) > 4 * min(errs):
            ax.set_yscale("log")
        if xs_all:
            lo, hi = min(xs_all), max(xs_all)
            pad = 0.15 * (hi - lo) if hi > lo else 0.15 * hi
            ax.set_xlim(max(lo - pad, lo / 1.3), hi + pad)
        from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

        for axis, scale in ((ax.xaxis, ax.get_xscale()), (ax.yaxis, ax.get_yscale())):
            if scale == "log":
                axis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
                axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
                axis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(panel.get("xlabel", "run time [s]"))
        ax.set_ylabel(panel.get("ylabel", "error"))
        ax.set_title(panel.get("title", ""), fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.suptitle(title + (" (--quick)" if quick else ""), fontsize=10)
    fig.tight_layout()
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f"{name}{'_quick' if quick else ''}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"wrote {path.relative_to(ROOT)}")
    return path
