"""Tables and growth laws of benchmark rows (plain text, one table per bench).

Growth laws: ``p50 = c * x^k`` fitted by least squares on ``log p50`` against ``log x`` (x = the
number of joints n, or of levels L), per method; with a fixed per-cycle cost the global fit
underestimates the asymptotic growth, so the slope between the two largest sizes and a
``p50 = a + b * x^k`` fit (fixed per-cycle cost plus a power law) are given too.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

from controller.bench.harness import BenchRow

TITLES = {
    "panda_pose": "Panda 7 DoF, 1 level (6-D pose) + mid-range objective + box, 1 kHz closed loop",
    "panda_3level": "Panda 7 DoF, 3 levels (pose, elbow position, posture) + box, 1 kHz closed loop",
    "hqp_backends": "hqp on the 3-level Panda, box active (|qdot| <= 0.3 rad/s): the compiled "
                    "cascade, then the reference cascade (kernel=False) with every installed QP backend",
    "scaling_n": "planar nR chains, 3 levels (tip x/y, link n/2 x/y, posture)",
    "scaling_n_box": "planar nR chains, 3 levels, box active (|qdot| <= 0.05 rad/s), hqp",
    "scaling_levels": "planar 20R chain, 1 to 5 levels",
    "peer_pink": "peer: pink (weighted QP) on the same Panda closed loop",
}


def _num(x: float, width: int = 9) -> str:
    return f"{x:{width}.1f}" if math.isfinite(x) else f"{'-':>{width}}"


def _statuses(row: BenchRow) -> str:
    st = row.extra.get("statuses") or {}
    total = sum(st.values()) or 1
    return ", ".join(f"{k} {100.0 * v / total:.0f}%" for k, v in sorted(st.items(),
                                                                     key=lambda kv: -kv[1]))


def format_table(bench: str, rows: Sequence[BenchRow]) -> str:
    """One bench's rows as an aligned text table (times in us)."""
    if not rows:
        return ""
    t = next((r.timing for r in rows if r.timing is not None), None)
    runs = f" ({t.cycles} cycles after {t.warmup} warm-up)" if t is not None else ""
    lines = [f"== {bench}: {TITLES.get(bench, bench)}{runs}"]
    bw = max([9] + [len(r.backend or "") for r in rows])  # qpsolvers:<name> is longer
    head = (f"{'case':<17} {'method':<17} {'backend':<{bw}} {'n':>4} {'L':>2} {'p50 us':>9} "
            f"{'p99 us':>9} {'max us':>9} {'fallb':>5} {'err um':>7}  statuses / note")
    lines += [head, "-" * len(head)]
    for r in rows:
        lead = (f"{r.name:<17} {r.method:<17} {r.backend or '-':<{bw}} {r.n:>4} {r.levels:>2}")
        if r.timing is None:
            lines.append(f"{lead} n/a: {r.na}")
            continue
        err = 1e6 * float(r.extra.get("max_tracking_error_m", math.nan))
        note = r.extra.get("note", "")
        tail = _statuses(r) + (f"; {note}" if note else "")
        lines.append(f"{lead} {_num(r.p50)} {_num(r.p99)} {_num(r.timing.max_us)} "
                     f"{int(r.extra.get('fallbacks', 0)):>5} {err:>7.1f}  {tail}")
    return "\n".join(lines)


def format_pink_ratios(rows: Sequence[BenchRow]) -> str:
    """The redctl / pink ratio matrix of p50 (and p99) of the Panda rows, or ''."""
    pinks = [r for r in rows if r.method == "pink" and r.timing is not None]
    mine = [r for r in rows if "pink_ratio_p50" in r.extra]
    if not pinks or not mine:
        return ""
    labels = list(mine[0].extra["pink_ratio_p50"])
    lines = ["redctl / pink cycle time, p50 (p99), same run:"]
    head = f"{'redctl row':<40}" + "".join(f"{lab:>22}" for lab in labels)
    lines += [head, "-" * len(head)]
    seen = set()
    for r in mine:
        key = (r.name, r.method, r.backend)
        if key in seen:
            continue
        seen.add(key)
        label = f"{r.method}{f'[{r.backend}]' if r.backend else ''} {r.name} ({r.p50:.0f} us)"
        cells = "".join(f"{r.extra['pink_ratio_p50'][lab]:>13.2f} ({r.extra['pink_ratio_p99'][lab]:.2f})"
                        for lab in labels)
        lines.append(f"{label:<40}{cells}")
    return "\n".join(lines)


def fit_power_law(xs: Iterable[float], ys: Iterable[float]) -> tuple[float, float]:
    """(c, k) of ``y = c * x^k``, least squares in log-log; NaNs when fewer than 2 points."""
    x = np.asarray(list(xs), dtype=float)
    y = np.asarray(list(ys), dtype=float)
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    if ok.sum() < 2:
        return math.nan, math.nan
    k, logc = np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)
    return float(math.exp(logc)), float(k)


def fit_offset_power_law(xs: Iterable[float], ys: Iterable[float], *,
                         exponents: Sequence[float] | None = None) -> tuple[float, float, float]:
    """Fit (a, b, k) of ``y = a + b * x^k`` with a, b >= 0.

    For each k on a grid (0.25 to 4 by 0.01, or ``exponents``) a, b by linear least squares
    weighted by 1/y (relative errors), the best k kept. NaNs with fewer than 3 points.
    """
    x = np.asarray(list(xs), dtype=float)
    y = np.asarray(list(ys), dtype=float)
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    x, y = x[ok], y[ok]
    if x.size < 3:
        return math.nan, math.nan, math.nan
    grid = np.arange(0.25, 4.0001, 0.01) if exponents is None else np.asarray(exponents)
    best = (math.inf, math.nan, math.nan, math.nan)
    w = 1.0 / y
    for k in grid:
        basis = np.column_stack([np.ones_like(x), x ** k]) * w[:, None]
        coef, *_ = np.linalg.lstsq(basis, y * w, rcond=None)
        a, b = (float(c) for c in coef)
        if a < 0.0 or b < 0.0:  # clamp to the boundary: one term only
            a, b = (0.0, float(np.dot(basis[:, 1], y * w) / np.dot(basis[:, 1], basis[:, 1]))) \
                if a < 0.0 else (float(np.sum(y * w * w) / np.sum(w * w)), 0.0)
        err = float(np.sum(((a + b * x ** k) - y) ** 2 * w * w))
        if err < best[0]:
            best = (err, a, b, float(k))
    return best[1], best[2], best[3]


def growth_laws(rows: Sequence[BenchRow]) -> list[dict[str, float | str]]:
    """Power laws of p50 against n (``scaling_n``) and against L (``scaling_levels``)."""
    out: list[dict[str, float | str]] = []
    for bench, var in (("scaling_n", "n"), ("scaling_levels", "levels")):
        sel = [r for r in rows if r.bench == bench and r.timing is not None]
        for method in dict.fromkeys(r.method for r in sel):
            pts = sorted((getattr(r, var), r.p50) for r in sel if r.method == method)
            c, k = fit_power_law([p[0] for p in pts], [p[1] for p in pts])
            _, k_last = fit_power_law([p[0] for p in pts[-2:]], [p[1] for p in pts[-2:]])
            a, b, k2 = fit_offset_power_law([p[0] for p in pts], [p[1] for p in pts])
            out.append({"bench": bench, "method": method, "variable": var, "c_us": c,
                        "exponent": k, "exponent_last": k_last, "fixed_us": a, "b_us": b,
                        "exponent_offset": k2, "points": len(pts)})
    return out


def format_growth(laws: Sequence[dict[str, float | str]]) -> str:
    """Growth laws as text lines, or ''."""
    if not laws:
        return ""
    head = ("growth of the p50 cycle time (least-squares fit in log-log; 'last': the slope "
            "between the two largest sizes; fixed + power: p50 = a + b x^k):")
    lines = [head]
    for law in laws:
        var = "n" if law["variable"] == "n" else "L"
        lines.append(f"  {law['bench']:<15} {law['method']:<6} p50 ~ {law['c_us']:.3g} us * "
                     f"{var}^{law['exponent']:.2f}   last {var}^{law['exponent_last']:.2f}   "
                     f"fixed + power: {law['fixed_us']:.3g} us + {law['b_us']:.3g} us * "
                     f"{var}^{law['exponent_offset']:.2f}   ({law['points']} points)")
    return "\n".join(lines)


def format_report(rows: Sequence[BenchRow]) -> str:
    """Every bench's table, the pink ratios and the growth laws."""
    parts = []
    for bench in dict.fromkeys(r.bench for r in rows):
        parts.append(format_table(bench, [r for r in rows if r.bench == bench]))
    for extra in (format_pink_ratios(rows), format_growth(growth_laws(rows))):
        if extra:
            parts.append(extra)
    return "\n\n".join(parts)


def _cell(text: str) -> str:
    """A Markdown table cell: pipes escaped."""
    return text.replace("|", "\\|")


def format_markdown(rows: Sequence[BenchRow]) -> str:
    """Every bench as a Markdown table (p50 / p99 [us], statuses), for docs/performance.md."""
    parts = []
    for bench in dict.fromkeys(r.bench for r in rows):
        sel = [r for r in rows if r.bench == bench]
        lines = [f"**{bench}**: {TITLES.get(bench, bench)}", "",
                 "| case | method | backend | n | L | p50 us | p99 us | fallbacks | statuses / note |",
                 "|---|---|---|---:|---:|---:|---:|---:|---|"]
        for r in sel:
            lead = f"| {r.name} | {r.method} | {r.backend or '-'} | {r.n} | {r.levels} |"
            if r.timing is None:
                lines.append(f"{lead} n/a | n/a | - | {_cell(str(r.na))} |")
                continue
            note = r.extra.get("note", "")
            tail = _cell(_statuses(r) + (f"; {note}" if note else ""))
            lines.append(f"{lead} {r.p50:.1f} | {r.p99:.1f} | {int(r.extra.get('fallbacks', 0))} "
                         f"| {tail} |")
        parts.append("\n".join(lines))
    ratios = format_pink_ratios(rows)
    if ratios:
        parts.append("```\n" + ratios + "\n```")
    growth = format_growth(growth_laws(rows))
    if growth:
        parts.append("```\n" + growth + "\n```")
    return "\n\n".join(parts)
