"""Results as a console table, Markdown (results.md) and CSV (results.csv).

One row per (scenario, method). The CSV always has the same leading columns
(:data:`CSV_COLUMNS`), then the per-level columns ``<metric>_<k>`` for k = 1..K levels
(:data:`LEVEL_METRICS`); cells that do not apply are empty. Floats are written with 10
significant digits. The console and Markdown tables show one section per scenario kind with
the columns that matter for it. Column meanings: docs/compare.md.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

CSV_COLUMNS: tuple[str, ...] = (
    "scenario", "kind", "method", "method_name", "options", "levels", "samples", "errors",
    "status_counts", "task_error_rms", "task_error_max", "track_rms", "track_max",
    "scale_min", "scale_mean", "dir_err_mean_deg", "dir_err_max_deg", "qdot_norm_mean",
    "qdot_norm_max", "box_violation_max", "H_start", "H_end", "H_delta",
    "n_algorithmic_singularity", "n_switches", "time_p50_us", "time_p99_us", "time_max_us",
    "lp_below_share", "lp_above_share", "lp_gap_mean", "lp_gap_max", "lp_scale_mean", "cert_checked",
    "cert_fail_share", "qdot", "expected", "expected_ok", "expected_max_diff", "note",
)
LEVEL_METRICS: tuple[str, ...] = ("err_rms", "err_max", "scale_min", "scale_mean",
                                  "dir_err_max_deg", "track_rms", "track_max")
#: columns that change from run to run (wall-clock timings)
TIMING_COLUMNS: tuple[str, ...] = ("time_p50_us", "time_p99_us", "time_max_us")


def fmt(value: Any, digits: int = 4) -> str:
    """Compact text of a cell: floats with ``digits`` significant decimals, '-' when missing."""
    if value is None or value == "":
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "NO"
    if isinstance(value, float):
        if math.isnan(value):
            return "-"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        if abs(value) < 1e-12:
            return f"{0.0:.{digits}f}"
        if abs(value) >= 1e5 or abs(value) < 10.0 ** (-digits):
            return f"{value:.{max(1, digits - 1)}e}"
        return f"{value:.{digits}f}"
    return str(value)


def _csv_cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.10g}"
    return str(value)


def level_columns(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """``err_rms_1, err_max_1, ..., track_max_K`` for the largest level count K of ``rows``."""
    k_max = 0
    for row in rows:
        for key in row:
            head, _, tail = key.rpartition("_")
            if head in LEVEL_METRICS and tail.isdigit():
                k_max = max(k_max, int(tail))
    return [f"{m}_{k}" for k in range(1, k_max + 1) for m in LEVEL_METRICS]


def write_csv(rows: Sequence[Mapping[str, Any]], path: str | Path) -> Path:
    """Write ``results.csv``: :data:`CSV_COLUMNS` then the per-level columns."""
    path = Path(path)
    columns = list(CSV_COLUMNS) + level_columns(rows)
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(columns)
        for row in rows:
            writer.writerow([_csv_cell(row.get(c)) for c in columns])
    return path


def read_csv(path: str | Path) -> list[dict[str, str]]:
    """The rows of a results.csv as dictionaries of strings."""
    with Path(path).open(newline="") as fh:
        return list(csv.DictReader(fh))


# --- tables ------------------------------------------------------------------------------------

Column = tuple[str, Callable[[Mapping[str, Any]], str]]


def _get(key: str, digits: int = 4) -> Callable[[Mapping[str, Any]], str]:
    return lambda row: fmt(row.get(key), digits)


def _pair(a: str, b: str, digits: int = 4) -> Callable[[Mapping[str, Any]], str]:
    return lambda row: f"{fmt(row.get(a), digits)} / {fmt(row.get(b), digits)}"


def _times(row: Mapping[str, Any]) -> str:
    return " / ".join(fmt(row.get(k), 1) for k in TIMING_COLUMNS)


def _expected(row: Mapping[str, Any]) -> str:
    if not row.get("expected"):
        return "-"
    mark = "ok" if row.get("expected_ok") else f"MISMATCH (max diff {fmt(row.get('expected_max_diff'))})"
    return f"{row['expected']} {mark}"


def _qdot(row: Mapping[str, Any]) -> str:
    text = row.get("qdot") or ""
    return "(" + ", ".join(fmt(float(x)) for x in text.split(";")) + ")" if text else "-"


SECTIONS: dict[str, tuple[str, list[Column]]] = {
    "oneshot": ("One-shot problems (raw method output at q0)", [
        ("scenario", _get("scenario")), ("method", _get("method")),
        ("status", _get("status_counts")), ("qdot [rad/s]", _qdot),
        ("|qdot|", _get("qdot_norm_max")), ("box viol.", _get("box_violation_max")),
        ("scale", _get("scale_min")), ("task err.", _get("task_error_max")),
        ("expected", _expected), ("t p50/p99/max [us]", _times),
    ]),
    "trajectory": ("Trajectories (executed motion; box violation of the raw output)", [
        ("scenario", _get("scenario")), ("method", _get("method")),
        ("track err. L1 rms/max", _pair("track_rms", "track_max")),
        ("track err. L2 max", _get("track_max_2")),
        ("scale min/mean", _pair("scale_min", "scale_mean", 3)),
        ("dir. err. max [deg]", _get("dir_err_max_deg", 2)),
        ("|qdot| max", _get("qdot_norm_max", 3)), ("box viol. max", _get("box_violation_max")),
        ("H start->end", _pair("H_start", "H_end", 3)),
        ("alg. sing.", _get("n_algorithmic_singularity")), ("switches", _get("n_switches")),
        ("statuses", _get("status_counts")), ("t p50/p99/max [us]", _times),
    ]),
    "random": ("Random problems (one equality task under a box)", [
        ("scenario", _get("scenario")), ("method", _get("method")),
        ("statuses", _get("status_counts")), ("scale mean", _get("scale_mean", 3)),
        ("below LP", _get("lp_below_share", 3)), ("gap mean/max", _pair("lp_gap_mean", "lp_gap_max", 3)),
        ("above LP", _get("lp_above_share", 3)),
        ("min-norm fail", _get("cert_fail_share", 3)), ("checked", _get("cert_checked")),
        ("box viol. max", _get("box_violation_max")), ("dir. err. max [deg]", _get("dir_err_max_deg", 2)),
        ("t p50/p99/max [us]", _times),
    ]),
}


def _render(headers: list[str], cells: list[list[str]], *, markdown: bool) -> str:
    if markdown:
        esc = [[c.replace("|", "\\|") for c in row] for row in cells]
        lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
        lines += ["| " + " | ".join(row) + " |" for row in esc]
        return "\n".join(lines)
    widths = [max(len(h), *(len(r[i]) for r in cells)) if cells else len(h) for i, h in enumerate(headers)]
    line = "  ".join(h.ljust(w) for h, w in zip(headers, widths))
    rule = "  ".join("-" * w for w in widths)
    body = ["  ".join(c.ljust(w) for c, w in zip(row, widths)) for row in cells]
    return "\n".join([line, rule, *body])


def tables(rows: Sequence[Mapping[str, Any]], *, markdown: bool = False) -> str:
    """One titled table per scenario kind present in ``rows``."""
    parts: list[str] = []
    for kind, (title, columns) in SECTIONS.items():
        sel = [r for r in rows if r.get("kind") == kind]
        if not sel:
            continue
        headers = [h for h, _ in columns]
        cells = [[f(r) for _, f in columns] for r in sel]
        parts.append((f"## {title}" if markdown else f"{title}\n") + ("\n\n" if markdown else "")
                     + _render(headers, cells, markdown=markdown))
    return "\n\n".join(parts)


def write_markdown(rows: Sequence[Mapping[str, Any]], path: str | Path, *,
                   header: str = "", failures: Iterable[str] = (), plots: Iterable[str] = ()) -> Path:
    """Write ``results.md``: a header, the tables, failed scenarios and links to the plots."""
    path = Path(path)
    parts = ["# redctl compare results", header.strip(), tables(rows, markdown=True)]
    fails = list(failures)
    if fails:
        parts.append("## Scenarios that did not run\n\n" + "\n".join(f"- `{f}`" for f in fails))
    plot_list = list(plots)
    if plot_list:
        parts.append("## Plots\n\n" + "\n".join(f"- [{Path(p).name}]({Path(p).name})" for p in plot_list))
    path.write_text("\n\n".join(p for p in parts if p) + "\n")
    return path
