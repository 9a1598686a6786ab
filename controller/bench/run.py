"""Run the benches: build each case, check the method can take it, time it, collect rows.

Benches (:data:`BENCHES`): the redctl ones of :mod:`controller.bench.cases` and
``peer_pink`` (pink with each of :data:`~controller.bench.peer_pink.PINK_SOLVERS` on the Panda
1-level problem, daqp on the 3-task one). The peer's rows are compared with the redctl Panda
rows of the same run (:func:`attach_pink_ratios`); when neither Panda bench is selected, the
peer bench measures its own redctl comparators (hqp and sns on both Panda problems).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

from controller.bench.cases import REDCTL_BENCHES, Case, bench_cases, not_applicable, panda_problem
from controller.bench.harness import BenchRow, time_loop
from controller.bench.peer_pink import PinkLoop, pink_available
from controller.errors import InputError, MethodError, UnknownNameError
from controller.qp import DEFAULT_BACKEND

PEER = "peer_pink"
#: every bench, in the order they run
BENCHES = (*REDCTL_BENCHES, PEER)
#: the Panda benches the peer is compared with
PANDA_BENCHES = ("panda_pose", "panda_3level")
#: pink variants measured: (QP solver, levels)
PINK_VARIANTS = (("daqp", 1), ("proxqp", 1), ("daqp", 3))

Progress = Callable[[str], None]


def run_case(case: Case, *, cycles: int, warmup: int, min_cycles: int = 1) -> BenchRow:
    """Time one redctl case; an n/a row when the method cannot take the stack.

    The method is first called once on the start configuration (``Controller.solve_raw``): a
    :class:`MethodError` there (e.g. a level type it refuses) makes the row n/a with the
    message, so a row never times the guard's zero fallback instead of the method.
    """
    row = BenchRow(case.bench, case.name, case.method, case.backend, case.n, case.levels)
    if case.note:
        row.extra["note"] = case.note
    reason = not_applicable(case.method, case.levels)
    if reason is not None:
        row.na = reason
        return row
    problem = case.build()
    loop = problem.loop(case.method, case.options)
    try:
        loop.controller.solve_raw(problem.q0)
    except MethodError as exc:
        row.na = str(exc)
        return row
    row.timing, summary = time_loop(loop, cycles=cycles, warmup=warmup, min_cycles=min_cycles)
    row.extra.update(summary)
    return row


def run_pink(solver: str, levels: int, *, cycles: int, warmup: int,
             min_cycles: int = 1) -> BenchRow:
    """Time pink with ``solver`` on the Panda problem with ``levels`` tasks (n/a without pink)."""
    name = "panda_pose" if levels == 1 else "panda_3level"
    row = BenchRow(PEER, name, "pink", solver, 7, levels,
                   extra={"note": "weighted tasks, QP in dq = v dt" if levels > 1
                          else "QP in dq = v dt"})
    reason = pink_available()
    if reason is not None:
        row.na = reason
        return row
    row.timing, summary = time_loop(PinkLoop(levels=levels, solver=solver), cycles=cycles,
                                    warmup=warmup, min_cycles=min_cycles)
    row.extra.update(summary)
    return row


def _peer_comparators() -> list[Case]:

    out = []
    for levels, name in ((1, "panda_pose"), (3, "panda_3level")):
        out.append(Case(PEER, name, "hqp", DEFAULT_BACKEND, 7, levels,
                        lambda L=levels: panda_problem(L)))
        out.append(Case(PEER, name, "sns", None, 7, levels, lambda L=levels: panda_problem(L)))
    return out


def select(only: str | Sequence[str] | None) -> list[str]:
    """The bench names to run: all, or those named (comma-separated or a list), in run order.

    Raises:
        UnknownNameError: a name that is not a bench (the benches are listed).
    """
    if only is None:
        return list(BENCHES)
    names = [s.strip() for s in (only.split(",") if isinstance(only, str) else only)]
    names = [s for s in names if s]
    if not names:
        raise InputError("--only", "one or more bench names", repr(only))
    for s in names:
        if s not in BENCHES:
            raise UnknownNameError("bench", s, BENCHES)
    return [b for b in BENCHES if b in names]


def run_benches(names: Iterable[str], *, cycles: int, warmup: int, min_cycles: int = 1,
                progress: Progress | None = None) -> list[BenchRow]:
    """Run the named benches (see :func:`select`) and return every row, pink ratios attached."""
    names = list(names)
    rows: list[BenchRow] = []
    say = progress or (lambda _msg: None)
    for bench in names:
        if bench == PEER:
            cases = [] if any(b in names for b in PANDA_BENCHES) else _peer_comparators()
            for case in cases:
                say(f"{bench}: {case.name} {case.method}")
                rows.append(run_case(case, cycles=cycles, warmup=warmup, min_cycles=min_cycles))
            for solver, levels in PINK_VARIANTS:
                say(f"{bench}: pink {solver} L{levels}")
                rows.append(run_pink(solver, levels, cycles=cycles, warmup=warmup,
                                     min_cycles=min_cycles))
            continue
        for case in bench_cases(bench):
            label = f"[{case.backend}]" if case.backend else ""
            say(f"{bench}: {case.name} {case.method}{label}")
            rows.append(run_case(case, cycles=cycles, warmup=warmup, min_cycles=min_cycles))
    attach_pink_ratios(rows)
    return rows


def pink_label(row: BenchRow) -> str:
    """``"pink[daqp] L1"``: how a pink row is named in ratio columns."""
    return f"pink[{row.backend}] L{row.levels}"


def attach_pink_ratios(rows: list[BenchRow]) -> None:
    """Give every measured redctl Panda row ``pink_ratio_p50`` / ``pink_ratio_p99``.

    Each is ``{pink label: redctl / pink}`` over the measured pink rows of the same run.
    """
    pinks = [r for r in rows if r.method == "pink" and r.timing is not None]
    if not pinks:
        return
    for r in rows:
        if r.method == "pink" or r.timing is None or r.n != 7 or not r.name.startswith("panda"):
            continue
        r.extra["pink_ratio_p50"] = {pink_label(p): round(r.p50 / p.p50, 4) for p in pinks}
        r.extra["pink_ratio_p99"] = {pink_label(p): round(r.p99 / p.p99, 4) for p in pinks}
