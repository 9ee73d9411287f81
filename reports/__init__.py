"""Everything pgv reads and writes: video, CSV schemas, the run manifest, figures and overlay video."""
