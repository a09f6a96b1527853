"""The render pipeline: a prepared render (VPLs, G-buffer, the method's structure, batches), its
batches shaded on one or several devices or as Dask tasks, and the image assembled."""
