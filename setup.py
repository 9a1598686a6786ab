"""Build of redctl's compiled kernels (optional): the hot paths of hqp and sns.

Everything else is in pyproject.toml. Each kernel is a Cython extension calling LAPACK through
scipy.linalg.cython_lapack; when it cannot be compiled (no C compiler), the install goes on
without it and redctl runs the same computation in Python (controller.methods._hqp_fast and
the fast path of controller.methods.sns).
"""

from __future__ import annotations

import numpy
from Cython.Build import cythonize
from setuptools import Extension, setup

#: (module, source): the closed-form HQP cascade and unsaturated SNS
KERNELS = [("controller.methods._hqp_ckernel", "controller/methods/_hqp_ckernel.pyx"),
           ("controller.methods._sns_ckernel", "controller/methods/_sns_ckernel.pyx")]

setup(ext_modules=cythonize(
    [Extension(name, [source], include_dirs=[numpy.get_include()],
               define_macros=[("NPY_NO_DEPRECATED_API", "NPY_1_7_API_VERSION")],
               extra_compile_args=["-O2"], optional=True)
     for name, source in KERNELS],
    language_level=3, quiet=True))
