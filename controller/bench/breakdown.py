"""Where a control cycle's time goes: each stage timed on its own at a steady-state point.

The closed loop is run ``settle`` cycles first; then, at the configuration reached, each stage
is called ``repeat`` times (:func:`controller.bench.harness.time_call`): the target update,
``Robot.update`` (FK + joint Jacobians + frame placements), each task's ``jacobian`` and
``bounds``, the cycle box, the whole ``Stack.evaluate``, the method alone on the evaluated
stack, the whole ``Controller.step`` and the whole loop cycle. The sum of the parts is not the
total: the totals also hold the glue (shape / finiteness checks, the guard, result objects).
"""

from __future__ import annotations

from typing import Any

from controller import guard
from controller.bench.cases import TIGHT_VELOCITY, Problem, panda_problem, planar_problem
from controller.bench.harness import Timing, time_call
from controller.errors import InputError
from controller.methods import get_method


def problem_named(case: str) -> Problem:
    """``panda_pose``, ``panda_3level``, ``panda_3level_box`` or ``planar_n<N>_L<L>``."""
    if case == "panda_pose":
        return panda_problem(1)
    if case == "panda_3level":
        return panda_problem(3)
    if case == "panda_3level_box":
        return panda_problem(3, velocity_limit=TIGHT_VELOCITY)
    if case.startswith("planar_n") and "_L" in case:
        n, levels = case.removeprefix("planar_n").split("_L", 1)
        if n.isdigit() and levels.isdigit():
            return planar_problem(int(n), int(levels))
    raise InputError("case", "panda_pose, panda_3level, panda_3level_box or planar_n<N>_L<L>",
                     repr(case))


def breakdown(problem: Problem, method: str, options: dict[str, Any] | None = None, *,
              settle: int = 300, repeat: int = 3000, rounds: int = 3
              ) -> list[tuple[str, Timing]]:
    """Time every stage of one cycle of ``problem`` with ``method`` (see the module docstring).

    Returns (stage label, per-call timing) pairs, in stage order. Each stage is timed
    ``rounds`` times (interleaved with the other stages) and the round with the lowest median
    is kept: on a shared machine that filters other processes out.
    """
    loop = problem.loop(method, options)
    for _ in range(settle):
        loop.cycle()
    controller, stack = loop.controller, problem.stack
    robot = stack.robot
    q, qd = loop.q.copy(), loop.qdot.copy()
    target = loop._targets[loop._k]
    func = get_method(method)
    opts = dict(options or {})

    stages: list[tuple[str, Any]] = []

    def add(label: str, fn: Any) -> None:
        stages.append((label, fn))

    add("task.set_target (moving target)", lambda: loop.task.set_target(**target))
    add("Robot.update (FK + Jacobians)", lambda: robot.update(q))
    for task in stack.tasks.values():
        add(f"  {task.name}.jacobian", lambda t=task: t.jacobian(robot))
        add(f"  {task.name}.bounds", lambda t=task: t.bounds(robot))
    for obj in stack.objectives:
        add(f"  {obj.name}.gradient", lambda o=obj: o.gradient(robot))
    add("CycleBounds.box", lambda: stack.bounds.box(q, qd))
    add("Stack.evaluate (total)", lambda: stack.evaluate(q, qdot_prev=qd))
    ev = stack.evaluate(q, qdot_prev=qd).copy()
    add(f"{method} alone", lambda: func(ev.levels, ev.box, gradient=ev.gradient, **opts))
    call = controller._solve
    sol = call(ev)
    add("  runtime method call", lambda: call(ev))
    add("  runtime guard", lambda: controller._guarded(sol, ev.box))
    add("Controller.step (total)", lambda: controller.step(q, qdot_prev=qd))
    add("loop cycle (total)", loop.cycle)
    best: dict[str, Timing] = {}
    for _ in range(max(1, int(rounds))):
        for label, fn in stages:
            t = time_call(fn, repeat=repeat)
            if label not in best or t.p50_us < best[label].p50_us:
                best[label] = t
    out = [(label, best[label]) for label, _ in stages]
    return out


def sequence_split(problem: Problem, method: str, options: dict[str, Any] | None = None, *,
                   settle: int = 300, cycles: int = 3000) -> list[tuple[str, Timing]]:
    """Per-stage times measured *inside* running closed-loop cycles.

    The stages run in sequence, so with the cache state of a real cycle (isolated calls are
    20-30 % faster).

    Each cycle runs the stages of ``Controller.step`` by hand, on the controller's own
    objects: target update, ``Stack.evaluate``, the method's per-cycle call, the guard
    (``guard.check_command`` on the raw output, ``_guarded`` when it is not exactly inside, the
    result's ``info``), and the integration of q. The fallback chain is not exercised.
    """
    import gc
    import time

    import numpy as np


    loop = problem.loop(method, options)
    for _ in range(settle):
        loop.cycle()
    controller, stack = loop.controller, problem.stack
    runner, task = controller._solve, loop.task
    guarded = controller._guarded
    check, passed = guard.check_command, guard.PASSED
    tol, work = controller.guard_tolerance, controller._work
    targets, dt = loop._targets, loop.dt
    clock = time.perf_counter_ns
    marks = np.zeros((cycles, 5), dtype=np.int64)
    q, qdot = loop.q, loop.qdot
    k = loop._k
    gc.collect()
    gc.disable()
    try:
        for i in range(cycles):
            t0 = clock()
            task.set_target(**targets[k])
            k = (k + 1) % len(targets)
            t1 = clock()
            ev = stack.evaluate(q, qdot_prev=qdot)
            t2 = clock()
            sol = runner(ev)
            t3 = clock()
            box = ev.box
            verdict = check(sol.qdot, box.lower, box.upper, tol=tol, work=work)
            good = sol if verdict is passed else guarded(sol, box, verdict)[0]
            good.info.update(fallback=None, raw_violation=verdict.excess, errors=[],
                             evaluated=ev, levels=ev.levels, box=box, cycle_time=0.0)
            t4 = clock()
            qdot = good.qdot
            q += qdot * dt
            t5 = clock()
            marks[i] = (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4)
    finally:
        gc.enable()
    labels = ("task.set_target", "Stack.evaluate", f"{method} (method call)",
              "guard (+ result info)", "integration q += qdot dt")
    out = [(lab, Timing.from_ns(marks[:, j], warmup=settle)) for j, lab in enumerate(labels)]
    out.append(("sum (one cycle)", Timing.from_ns(marks.sum(axis=1), warmup=settle)))
    return out


def format_breakdown(title: str, stages: list[tuple[str, Timing]]) -> str:
    """The stages as a text table: p50 and p99 per call [us]."""
    lines = [title, f"{'stage':<40} {'p50 us':>8} {'p99 us':>8}"]
    lines += [f"{label:<40} {t.p50_us:>8.2f} {t.p99_us:>8.2f}" for label, t in stages]
    return "\n".join(lines)
