"""Build of redctl's compiled kernels (optional): the hot paths of hqp, sns, the cycle and
collision.

Everything else is in pyproject.toml. Each kernel is a Cython extension calling LAPACK and
BLAS through scipy.linalg.cython_lapack / cython_blas; when it cannot be compiled (no C
compiler, a failing compiler), the install goes on without it and redctl runs the same
computation in Python (the reference paths: controller.methods.hqp.cascade and
controller.methods.sns.level, controller.collision.reference; for controller._cycle_kernel the
task fills, the box and the guard as written in tasks/ and controller/). ``redctl bench``
prints which kernels are compiled.
"""

from __future__ import annotations

import sys

import numpy
from Cython.Build import cythonize
from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

#: (module, source): the closed-form HQP cascade, unsaturated SNS, the cycle's fixed cost
KERNELS = [("controller.methods.hqp._kernel", "controller/methods/hqp/_kernel.pyx"),
           ("controller.methods.sns._kernel", "controller/methods/sns/_kernel.pyx"),
           ("controller._cycle_kernel", "controller/_cycle_kernel.pyx"),
           ("controller.collision._kernel", "controller/collision/_kernel.pyx")]
#: extra compiler flags per kernel: the cycle kernel repeats the references' arithmetic bit
#: for bit, so no fused multiply-add contraction
EXTRA_ARGS = {"controller._cycle_kernel": ["-ffp-contract=off"]}
#: where the kernels' shared Cython include (``_ckernel_common.pxi``) is found
INCLUDE_PATH = ["controller/methods"]


class OptionalBuildExt(build_ext):
    """build_ext that leaves out (with a warning) a kernel whose compilation fails.

    setuptools' own ``Extension(optional=True)`` was not honoured by the editable install
    (``pip install -e``) with a failing compiler: the whole install stopped. A failed kernel
    is also dropped from the extensions, so that no step looks for its library afterwards.
    """

    def build_extensions(self) -> None:
        built = []
        for ext in self.extensions:
            try:
                self.build_extension(ext)
            except Exception as exc:  # noqa: BLE001 - any compiler failure: go on without it
                print(f"warning: {ext.name} not compiled ({exc}); its Python reference is used",
                      file=sys.stderr)
            else:
                built.append(ext)
        self.extensions = built


setup(
    ext_modules=cythonize(
        [Extension(name, [source], include_dirs=[numpy.get_include()],
                   define_macros=[("NPY_NO_DEPRECATED_API", "NPY_1_7_API_VERSION")],
                   extra_compile_args=["-O2", *EXTRA_ARGS.get(name, [])], optional=True)
         for name, source in KERNELS],
        language_level=3, quiet=True, include_path=INCLUDE_PATH),
    cmdclass={"build_ext": OptionalBuildExt},
)
