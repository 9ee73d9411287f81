"""The one compiled part of pgv, for setuptools: everything else is declared in pyproject.toml.

``pgv.perceptibility._kernels`` holds the compiled per-frame loops of attention, superpixels, tracking, the hull
and classification (:mod:`pgv.perceptibility.kernels`). Its build is optional: where it fails (no C compiler), the
installation goes on and pgv runs the numpy implementations of the same loops.
"""

import sys

from setuptools import Extension, setup

# GCC and Clang: let the compiler vectorize the float32 sums of each pixel block (it may then add them in another
# order, which is all these flags allow: no finite-math or reciprocal approximations; infinities and NaN keep
# their meaning).
FLAGS = [] if sys.platform == "win32" else [
    "-O3", "-fno-math-errno", "-fno-trapping-math", "-fassociative-math", "-fno-signed-zeros",
]

# One C file per topic (perceptibility/csrc/kernels.h lists them); the headers are dependencies of each.
SOURCES = [
    f"perceptibility/csrc/{name}.c"
    for name in ("module", "superpixels", "maxima", "saliency", "assignment", "matching", "hull", "classify")
]

setup(ext_modules=[
    Extension(
        "pgv.perceptibility._kernels", SOURCES, extra_compile_args=FLAGS, optional=True,
        depends=["perceptibility/csrc/kernels.h", "perceptibility/csrc/exact_fp.h"],
    ),
])
