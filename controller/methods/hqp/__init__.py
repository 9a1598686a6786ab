"""Hierarchical QP (HQP), by role: the method, its cascade, the level QPs, the task scaling.

* :mod:`~controller.methods.hqp.method`: :func:`hqp`, :class:`Hqp` and :class:`HqpOptions`
  (the options, the closed-form call, the Solution);
* :mod:`~controller.methods.hqp.cascade`: the lexicographic cascade (the readable reference
  path: the test oracle, and what runs where no C compiler is found);
* :mod:`~controller.methods.hqp.level_qp`: the exact one-dimensional level QP;
* :mod:`~controller.methods.hqp.scaling`: the largest scale of a scaled equality level;
* :mod:`~controller.methods.hqp.rowspace`: the pivoted QR of a level's rows (one rank rule);
* :mod:`~controller.methods.hqp.state`: the typed values the cascade hands around;
* ``_kernel`` (``_kernel.pyx``): the compiled closed-form equality cascade (setup.py builds
  it where a C compiler is found).
"""

from controller.methods.hqp.method import COMPILED_KERNEL, Hqp, HqpOptions, hqp

__all__ = ["COMPILED_KERNEL", "Hqp", "HqpOptions", "hqp"]
