"""The measurement tools: the scripts behind figures of the docs that the bench does not make,
each run as `python -m wspd_cl.tools.NAME ARGS` from a source checkout (`--help` says what it
measures, its sizes and about how long it takes), each smoke-tested at a tiny size by
tests/test_tools.py. The last layer: a tool may import any other, the bench included.

- common.py: what they share; every scene, VPL set, BVH, settings and G-buffer a tool renders
  from is set up there (measured_scene, MeasuredScene), and its brute-force reference read
  from the bench's cache.
- distributed_measure: docs/distributed.md (what `render --scheduler` sends; one process
  against a LocalCluster).
- slc_measure: docs/design.md §8 (where slc's time goes, two importances, 16 spp).
- surface_measure: what surfaces beyond Lambertian cost the scenes without them (this checkout
  against a base commit), and the gallery against Mitsuba's two truths (--truth).
- wspd_lit_measure: docs/wspd-lit.md (normal cones of the clusters used, the estimate's cost).
- wspd_tiles_*: docs/wspd-tiles.md and its notes: where the time goes (wspd_tiles_measure), the
  check inside a node (check), the estimate against the truth (estimate), corrected estimates
  and the estimate's floor over seeds (corrections, fronts_summary over their records), heavy
  tiles (heavy_tiles), the knob over seeds at 96² and 512² (seeds, seeds512), gather points
  (spp, spp_knob) and the knob that reaches Lightcuts' error in a bench fronts record
  (knob_at_parity)."""
