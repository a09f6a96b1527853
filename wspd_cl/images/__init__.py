"""Images on disk and against each other: EXR / PNG files written atomically, error metrics,
and the caches of rendered references and truths."""
