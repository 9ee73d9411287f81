"""Which implementation runs six per-frame passes of the method: compiled, or numpy (design §12).

The superpixels' local k-means (:func:`pgv.perceptibility.superpixels._local_kmeans`), the local maxima of Itti's
normalization operator (:func:`pgv.perceptibility.attention._normalization_factors`), the centre–surround pass of
the saliency map up to the sum level (:func:`pgv.perceptibility.attention.saliency_from_lab`, steps 4–6), the
tracker's linear assignment (:func:`pgv.perceptibility.assignment.linear_sum_assignment`), the convex hull and its
centre (:func:`pgv.perceptibility.hull.hull_vertices_and_centre`) and the classification's perceptibilities under the
``rot2`` task (:func:`pgv.perceptibility.classify._measures`) each have two implementations of one algorithm:

* **compiled** — ``pgv.perceptibility._kernels``, a C extension built when pgv is installed
  (``perceptibility/csrc/``, one C file per pass): one pass over the data, no per-call cost;
* **numpy** — the vectorized numpy and OpenCV code, kept in the modules above as the reference the tests hold the
  compiled one to (``tests/test_kernels.py``, ``tests/test_assignment.py``): the same maxima, counts and factors;
  saliency maps within float32 round-off; the same superpixel sums except where a pixel is within round-off of two
  seeds; the same pairs as SciPy's assignment; the same hull and centre to the bit, and perceptibilities within
  round-off of the SVDs (closed forms, exact to round-off, where the SVD of a rounded block loses digits).

The compiled one is used when it was built. The numpy one is used when it was not (an installation without a C
compiler; the build of the extension is optional), after :func:`select` ``("numpy")``, and in every pgv command
run with the environment variable ``PGV_KERNELS=numpy``. ``run.json`` records which ran (``"kernels"``).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from types import ModuleType

__all__ = ["IMPLEMENTATIONS", "KERNELS_VARIABLE", "compiled", "implementation", "select", "using"]

#: The environment variable that, set to ``numpy`` when pgv starts, makes it use the numpy implementations (read by
#: :mod:`pgv.run`, since the method itself reads no environment).
KERNELS_VARIABLE = "PGV_KERNELS"

#: The names :func:`select` takes.
IMPLEMENTATIONS = ("compiled", "numpy")

# The version the Python side expects of the extension: an extension built from an older source is not used.
_VERSION = 6


def _load() -> ModuleType | None:
    try:
        from pgv.perceptibility import _kernels
    except ImportError:
        return None
    return _kernels if getattr(_kernels, "VERSION", None) == _VERSION else None


_BUILT = _load()

#: The compiled module, or None when the numpy implementations run (module docstring).
compiled: ModuleType | None = _BUILT


def select(name: str) -> str:
    """Use the ``"compiled"`` (where it was built) or the ``"numpy"`` implementations in this process.

    Returns
    -------
    str
        The implementation now in use (:func:`implementation`): ``"numpy"`` when the compiled one was asked for but
        not built.

    Raises
    ------
    ValueError
        If ``name`` is neither.
    """
    global compiled
    if name not in IMPLEMENTATIONS:
        raise ValueError(f"kernels must be one of {', '.join(IMPLEMENTATIONS)}, got {name!r}")
    compiled = _BUILT if name == "compiled" else None
    return implementation()


def implementation() -> str:
    """``"compiled"`` or ``"numpy"``: which implementation the analysis uses in this process."""
    return "numpy" if compiled is None else "compiled"


@contextmanager
def using(name: str) -> Iterator[str]:
    """:func:`select` ``name`` within the block (for the whole process), and the implementation before it after.

    Yields
    ------
    str
        The implementation in use within the block.
    """
    before = implementation()
    try:
        yield select(name)
    finally:
        select(before)
