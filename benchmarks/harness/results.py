"""Benchmark results: a plain-text table, the machine they ran on, the JSON file."""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path
from typing import Any

from benchmarks.harness import RESULTS, ROOT


def table(rows: list[dict[str, Any]], columns: list[tuple[str, str, str]]) -> str:
    """A plain-text table: columns are (header, key, format)."""
    cells = [[h for h, _, _ in columns]]
    for row in rows:
        cells.append(
            [
                format(row[k], f) if row.get(k) is not None and f else str(row.get(k, ""))
                for _, k, f in columns
            ]
        )
    widths = [max(len(r[i]) for r in cells) for i in range(len(columns))]
    lines = ["  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) for r in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def machine() -> dict[str, Any]:
    import snow_core

    return {
        "cpus": os.cpu_count(),
        "loadAverage": [round(x, 2) for x in os.getloadavg()],
        "openvdb": snow_core.openvdb_version(),
        "python": sys.version.split()[0],
        "time": time.strftime("%Y-%m-%d %H:%M:%S"),
    }


def write_results(name: str, data: dict[str, Any], quick: bool) -> Path:
    """benchmarks/results/<name>.json (``<name>_quick.json`` for --quick), atomically."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f"{name}{'_quick' if quick else ''}.json"
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps({"quick": quick, "machine": machine(), **data}, indent=1))
    tmp.replace(path)
    print(f"wrote {path.relative_to(ROOT)}")
    return path
