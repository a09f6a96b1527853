"""The path-traced truth: a scene converted to Mitsuba 3 and rendered with its path tracer (or
our diffuse-depth integrator for specular scenes)."""
