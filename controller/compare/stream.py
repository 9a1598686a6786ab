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
import re
from array import array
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


_NUMERIC = ("problem", "solve_time_s", "scale", "residual", "dir_err_deg", "qdot_norm",
            "box_violation", "lp_scale")


def _read(directory: Path, label: str) -> dict[str, Any]:
    """The method's file as typed columns sorted by problem index, plus its counts.

    Numbers go to ``array('d')`` columns, the certificate and the selection to small integer
    codes, statuses to a counter: about 75 bytes per problem, whatever the text.
    """
    num = {c: array("d") for c in _NUMERIC}
    cert, minor = array("b"), array("q")
    minors: dict[str, int] = {}
    statuses: Counter[str] = Counter()
    switched = 0
    first_error: tuple[float, str] | None = None
    path = method_file(directory, label)
    if path.is_file():
        with path.open(newline="") as fh:
            reader = csv.reader(fh)
            head = next(reader, None) or list(COLUMNS)
            at = {c: head.index(c) for c in COLUMNS}
            for row in reader:
                for c in _NUMERIC:
                    num[c].append(float(row[at[c]]))
                ce = row[at["cert"]]
                cert.append(-1 if ce == "" else int(ce))
                mi = row[at["minor"]]
                minor.append(-1 if mi == "" else minors.setdefault(mi, len(minors)))
                statuses[row[at["status"]]] += 1
                switched += row[at["switched"]] == "1"
                err = row[at["error"]]
                if err and (first_error is None or num["problem"][-1] < first_error[0]):
                    first_error = (num["problem"][-1], err)
    order = np.argsort(np.frombuffer(num["problem"], float), kind="stable")
    cols: dict[str, Any] = {c: np.frombuffer(v, float)[order] for c, v in num.items()}
    cols["cert"] = np.frombuffer(cert, np.int8)[order]
    cols["minor"] = np.frombuffer(minor, np.int64)[order]
    cols.update(statuses=statuses, switched=switched, first_error=first_error and first_error[1])
    return cols


def _count_switches(switched: int, minors: np.ndarray) -> int:
    """As :func:`controller.compare.metrics.count_switches`, on the flags and selection codes."""
    if switched:
        return switched
    seq = minors[minors >= 0]
    return int(np.count_nonzero(seq[1:] != seq[:-1]))


def summary_row(directory: Path, label: str) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The results-row columns of one method read back from its file, and its series.

    The columns are those of :func:`controller.compare.metrics.aggregate` (one level) plus
    :func:`~controller.compare.metrics.random_columns`, for the problems in the files.
    """
    c = _read(directory, label)
    n = int(c["problem"].size)
    if n == 0:
        return {"samples": 0}, {}
    res, sca, dirs = c["residual"], c["scale"], c["dir_err_deg"]
    norms, viol, times = c["qdot_norm"], c["box_violation"], c["solve_time_s"]
    st = mt._nan_stat
    out: dict[str, Any] = {
        "samples": n,
        "errors": c["statuses"].get(mt.ERROR, 0),
        "task_error_rms": st(res, "rms"), "task_error_max": st(res, "max"),
        "scale_min": st(sca, "min"), "scale_mean": st(sca, "mean"),
        "dir_err_mean_deg": st(dirs, "mean"), "dir_err_max_deg": st(dirs, "max"),
        "qdot_norm_mean": st(norms, "mean"), "qdot_norm_max": st(norms, "max"),
        "box_violation_max": st(viol, "max"),
        "n_algorithmic_singularity": c["statuses"].get(ALGORITHMIC_SINGULARITY, 0),
        "n_switches": _count_switches(c["switched"], c["minor"]),
        "status_counts": mt.format_counts(dict(sorted(c["statuses"].items()))),
        "err_rms_1": st(res, "rms"), "err_max_1": st(res, "max"),
        "scale_min_1": st(sca, "min"), "scale_mean_1": st(sca, "mean"),
        "dir_err_max_deg_1": st(dirs, "max"),
    }
    out.update(mt.time_stats_us(times))
    if c["first_error"]:
        out["note"] = c["first_error"]
    lp = c["lp_scale"]
    certs = [None if v < 0 else bool(v) for v in c["cert"].tolist()]
    out.update(mt.random_columns(sca, lp, certs))
    series = {"t": c["problem"], "residuals": res[:, None], "scales": sca[:, None],
              "solve_time_us": times * 1e6, "box_violation": viol, "lp_scale": lp}
    return out, series
