"""The LAPACK routines and numpy reductions the SNS modules call directly, bound once.

:mod:`~controller.methods.sns.level` and :mod:`~controller.methods.sns.optimal` call LAPACK
with positional arguments and the ufunc reductions instead of ``np.max`` /
``np.linalg.norm``, whose Python wrappers cost more than the arithmetic at these sizes; a
module-level name is also found faster than an attribute chain such as
``np.maximum.reduce``.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

geqp3 = lapack.dgeqp3
geqrf = lapack.dgeqrf
orgqr = lapack.dorgqr
trtrs = lapack.dtrtrs
posv = lapack.dposv
einsum = np.einsum
zeros = np.zeros
absolute = np.abs
where = np.where
max_reduce = np.maximum.reduce
min_reduce = np.minimum.reduce
and_reduce = np.logical_and.reduce
or_reduce = np.logical_or.reduce
