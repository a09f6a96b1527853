"""Build variants: every -D flag a kernel build takes, in one table.

Every build takes the shared constants (device/kernel_constants.py, `build_defines`) and the
platform's own options (device/opencl.py, `base_build_options`). A variant adds flags on top;
each Device builds one variant (Device.with_variant gives its twins on the same context and
queue). The variant a scene needs travels with the scene on the device
(DeviceScene.device_for), so no caller picks a build by hand."""
from __future__ import annotations

from dataclasses import dataclass, fields

# flag name: (the -D option, what it changes, where it is set)
VARIANT_FLAGS = {
    "cutouts": ("-DWSPD_CL_CUTOUTS", "BVH nodes with alpha cut-out rows, tested in every "
                "traversal (kernels/include/bvh.h)", "a scene with cut-outs (DeviceScene)"),
    "skip_shadow_rays": ("-DWSPD_CL_SKIP_SHADOW_RAYS", "every shadow ray taken as unoccluded, "
                         "untraced: the cut and the shading alone (kernels/include/shading.h)",
                         "the bench's split of render time (bench/runner.py)"),
    "slc_skip_descent": ("-DWSPD_CL_SLC_SKIP_DESCENT", "Stochastic Lightcuts takes each cut "
                         "node's light at its representative, drawing nothing (kernels/slc.cl)",
                         "the slc_measure tool's split of slc's time (wspd_cl/tools)"),
}


@dataclass(frozen=True)
class BuildVariant:
    """Which flags of VARIANT_FLAGS a build takes (all False: the plain build)."""
    cutouts: bool = False
    skip_shadow_rays: bool = False
    slc_skip_descent: bool = False

    def options(self) -> tuple[str, ...]:
        """The -D options of the flags that are set, in VARIANT_FLAGS' order."""
        return tuple(VARIANT_FLAGS[f.name][0] for f in fields(self) if getattr(self, f.name))


assert [f.name for f in fields(BuildVariant)] == list(VARIANT_FLAGS)
