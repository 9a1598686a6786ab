"""Build of redctl's one compiled module, the HQP closed-form kernel (optional).

Everything else is in pyproject.toml. The kernel is a Cython extension calling LAPACK through
scipy.linalg.cython_lapack; when it cannot be compiled (no C compiler), the install goes on
without it and redctl runs the same computation in Python (controller.methods._hqp_fast).
"""

from __future__ import annotations

import numpy
from Cython.Build import cythonize
from setuptools import Extension, setup

KERNEL = Extension(
    "controller.methods._hqp_ckernel",
    ["controller/methods/_hqp_ckernel.pyx"],
    include_dirs=[numpy.get_include()],
    define_macros=[("NPY_NO_DEPRECATED_API", "NPY_1_7_API_VERSION")],
    extra_compile_args=["-O2"],
    optional=True,
)

setup(ext_modules=cythonize([KERNEL], language_level=3, quiet=True))
