"""The bench wing: the measurements of `wspd-cl bench` (and its --quick, --stress, --devices and
--truth modes), `bench-build` and `bench-rays`, and the pages they write.

Running:
- plan.py: BenchPlan (what `bench` measures), QUICK_PLAN, the methods' knobs.
- shared.py: what every bench shares: one VPL set for every method, timed progress lines,
  the run's metadata.
- runner.py: Bench, the speed-against-accuracy sweeps and the stress table.
- seeds.py: `bench --stress`'s table over the representatives' seeds.
(The brute-force references on disk, ReferenceCache, are wspd_cl/images/cache.py's: `wspd-cl truth`
caches its truths there too.)
- records.py: one measured setting as a flat record dict; BenchResult, DefaultMaps, Reference.
- cross_device.py: `bench --devices`, every method on every device alone and all together.
- samples.py: `bench --samples`, gather points per pixel: the cost growth with spp, the errors
  and fronts against brute force at the same spp, the edge picture, and its results section.
- against_truth.py: `bench --truth`, the VPL images against Mitsuba 3's path-traced truth
  (wspd_cl/truth/mitsuba.py) as the VPL count and the clamp vary, and against the path tracer itself.
- build.py: `bench-build`, the build cost of the clustering structures, and its report.
- rays.py: `bench-rays` (and the peer section of `bench`), ray throughput of the any-hit
  kernel on shadow rays and of the closest-hit kernel on camera rays, and of Embree on the same
  rays.

Reporting:
- analysis.py: pure functions over records: error-time fronts, equal-error ratios, growth
  exponents, worst cases.
- report.py: markdown tables, CSV and JSON, and the results page's sections between markers.
- results_page.py, stability_section.py, devices_section.py, truth_section.py: what `bench`,
  `bench --stress`, `bench --devices` and `bench --truth` write into docs/results.md and its
  assets folder (truth_section.py also the README's truth block).
- charts.py: the matplotlib charts and heat maps.
- readme_figures.py: the README's figures block, a short summary of the last full run (the
  full tables and verdicts are on docs/results.md), and the writer of the README's blocks.

Command line:
- options.py: the bench commands' argparse parsers and their option rules.
- commands.py: what each bench command runs, from its parsed options.
"""
