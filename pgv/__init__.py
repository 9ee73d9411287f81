"""pgv: batch analyzer for underwater dive videos (motion perceptibility for visual AUV guidance).

The distribution (``pgv-reef``) installs this one package. Its subsystems, each a subpackage, in the order the data
flows (docs/design.md, "Layout"): ``perceptibility`` (the method), ``video`` (decoding), ``reports`` (what a run
writes and draws), ``synthetic`` (dives with ground truth), ``run`` (one video into one run folder), ``batch``
(archives), ``evaluation``, ``cli`` (the ``pgv`` command). The API for notebooks::

    import pgv
    run = pgv.analyze("dive.mp4", "runs/dive", foas=8)   # or pgv.load_run("runs/dive")
    run.foas.groupby("segment").size()

Names are imported when first used: ``import pgv`` costs nothing.
"""

from pgv._lazy import lazy_exports

_EXPORTS = {"analyze": "api", "load_run": "api", "Run": "api", "__version__": "_version"}
__all__ = ["Run", "__version__", "analyze", "load_run"]
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
