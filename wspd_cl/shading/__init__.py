"""The render pipeline: VPLs from light paths, the G-buffer of gather points, the method's
shading in batches on one or several devices (or Dask workers), and the image assembled."""
