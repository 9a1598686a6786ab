"""Saturation in the Null Space (SNS, and Opt-SNS), by role.

* :mod:`~controller.methods.sns.method`: :func:`sns`, :class:`Sns` and :class:`SnsOptions`
  (the options, the loop over the levels, the Solution);
* :mod:`~controller.methods.sns.level`: one SNS level (the readable reference path: the test
  oracle, and what runs where no C compiler is found), its QR and its task scaling;
* :mod:`~controller.methods.sns.optimal`: the Opt-SNS step of one level;
* ``_kernel`` (``_kernel.pyx``): the compiled path of a cycle where no joint saturates
  (setup.py builds it where a C compiler is found).
"""

from controller.methods.sns.method import COMPILED_KERNEL, Sns, SnsOptions, sns

__all__ = ["COMPILED_KERNEL", "Sns", "SnsOptions", "sns"]
