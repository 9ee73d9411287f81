"""pgv's pure core: arrays in, arrays and dataclasses out; no file or video I/O.

Read in the order the data flows: camera -> jacobian -> measure -> hull / classify -> attention ->
tracking -> mask -> servo -> pipeline.
"""

from perceptibility.camera import DEFAULT_HFOV_DEG, Camera

__all__ = ["DEFAULT_HFOV_DEG", "Camera"]
