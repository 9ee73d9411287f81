"""Video in and out (``pgv.video``): the source interface over OpenCV, the writers, and decoding ahead of the
analysis in a thread or a forked process (docs/design.md, "Layout")."""
