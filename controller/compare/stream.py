"""Random suites streamed to disk (``stream: true``): one CSV file per chunk, then a summary.

For suites of 10^5+ problems the client does not keep the samples: as each chunk's output
arrives (from any executor, in completion order) :func:`write_chunk` appends one line per
problem to the method's file ``<out>/<scenario>.problems/<method label>.csv`` and the output is
dropped. At the end :func:`summary_row` reads the files back, one method at a time, as columns
of scalars sorted by problem index
(never as :class:`~controller.compare.metrics.Sample` objects), and computes the same row as the
in-memory path (:func:`controller.compare.metrics.aggregate` and
:func:`~controller.compare.metrics.random_columns` on the same values in the same order; floats
are written with ``repr``, so they read back exactly). The chunk files stay in the output
directory (columns: :data:`COLUMNS`) for further analysis; a problem missing from a file is one
of a chunk that failed.
"""

from __future__ import annotations

import csv
import itertools
import re
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from controller.compare import metrics as mt
from controller.problem import ALGORITHMIC_SINGULARITY

#: columns of a chunk file, one line per (problem, method)
COLUMNS = ("problem", "method", "status", "solve_time_s", "scale", "residual", "dir_err_deg",
           "qdot_norm", "box_violation", "lp_scale", "cert", "switched", "minor", "error")


def stream_dir(out: str | Path, scenario_name: str) -> Path:
    """``<out>/<scenario>.problems``, the chunk files' directory."""
    return Path(out) / f"{scenario_name}.problems"


def method_file(directory: Path, label: str) -> Path:
    """The file of the method labelled ``label`` (other than word characters, ``.``, ``-``: ``_``)."""
    return directory / (re.sub(r"[^\w.-]", "_", label) + ".csv")


def start(directory: Path, labels: list[str]) -> None:
    """Create the directory and one file per method with its header (an earlier run's is replaced)."""
    directory.mkdir(parents=True, exist_ok=True)
    for label in labels:
        with method_file(directory, label).open("w", newline="") as fh:
            csv.writer(fh).writerow(COLUMNS)


def _f(x: float) -> str:
    return repr(float(x))


def write_chunk(directory: Path, output: Any) -> None:
    """Append one chunk's output (a :class:`~controller.compare.runner.UnitOutput`)."""
    for label, samples in output.samples.items():
        certs = output.certificates[label]
        with method_file(directory, label).open("a", newline="") as fh:
            w = csv.writer(fh)
            for i, s, lp, c in zip(output.indices, samples, output.lp_scales, certs):
                w.writerow([i, label, s.status, _f(s.solve_time), _f(s.scales[0]), _f(s.residuals[0]),
                            _f(s.direction_errors[0]), _f(np.linalg.norm(s.qdot)), _f(s.box_violation),
                            _f(lp), "" if c is None else int(c), int(s.switched),
                            "" if s.minor is None else repr(s.minor), s.error or ""])


def _read(directory: Path, label: str) -> dict[str, list[str]]:
    """The method's columns as strings, sorted by problem index."""
    cols: dict[str, list[str]] = {c: [] for c in COLUMNS}
    path = method_file(directory, label)
    if not path.is_file():
        return cols
    with path.open(newline="") as fh:
        reader = csv.reader(fh)
        next(reader, None)
        for row in reader:
            for c, v in zip(COLUMNS, row):
                cols[c].append(v)
    order = np.argsort(np.array([int(v) for v in cols["problem"]], dtype=np.int64), kind="stable")
    return {c: [v[k] for k in order] for c, v in cols.items()}


def _arr(values: list[str]) -> np.ndarray:
    return np.array([float(v) for v in values], float)


def _count_switches(switched: list[str], minors: list[str]) -> int:
    flagged = sum(1 for s in switched if s == "1")
    if flagged:
        return flagged
    seq = [m for m in minors if m != ""]
    return sum(1 for a, b in itertools.pairwise(seq) if a != b)


def summary_row(directory: Path, label: str) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The results-row columns of one method read back from its file, and its series.

    The columns are those of :func:`controller.compare.metrics.aggregate` (one level) plus
    :func:`~controller.compare.metrics.random_columns`, for the problems in the files.
    """
    c = _read(directory, label)
    n = len(c["problem"])
    if n == 0:
        return {"samples": 0}, {}
    res, sca, dirs = _arr(c["residual"]), _arr(c["scale"]), _arr(c["dir_err_deg"])
    norms, viol, times = _arr(c["qdot_norm"]), _arr(c["box_violation"]), _arr(c["solve_time_s"])
    st = mt._nan_stat
    out: dict[str, Any] = {
        "samples": n,
        "errors": sum(1 for s in c["status"] if s == mt.ERROR),
        "task_error_rms": st(res, "rms"), "task_error_max": st(res, "max"),
        "scale_min": st(sca, "min"), "scale_mean": st(sca, "mean"),
        "dir_err_mean_deg": st(dirs, "mean"), "dir_err_max_deg": st(dirs, "max"),
        "qdot_norm_mean": st(norms, "mean"), "qdot_norm_max": st(norms, "max"),
        "box_violation_max": st(viol, "max"),
        "n_algorithmic_singularity": sum(1 for s in c["status"] if s == ALGORITHMIC_SINGULARITY),
        "n_switches": _count_switches(c["switched"], c["minor"]),
        "status_counts": mt.format_counts(dict(sorted(Counter(c["status"]).items()))),
        "err_rms_1": st(res, "rms"), "err_max_1": st(res, "max"),
        "scale_min_1": st(sca, "min"), "scale_mean_1": st(sca, "mean"),
        "dir_err_max_deg_1": st(dirs, "max"),
    }
    out.update(mt.time_stats_us(times))
    first_error = next((e for e in c["error"] if e), None)
    if first_error:
        out["note"] = first_error
    lp = _arr(c["lp_scale"])
    certs = [None if v == "" else v == "1" for v in c["cert"]]
    out.update(mt.random_columns(sca, lp, certs))
    series = {"t": _arr(c["problem"]), "residuals": res[:, None], "scales": sca[:, None],
              "solve_time_us": times * 1e6, "box_violation": viol, "lp_scale": lp}
    return out, series
