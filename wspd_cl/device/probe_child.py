"""The probe's child process (wspd_cl.device.probe.probe_in_child starts it): finds the device the
request names, runs the probe function it names, and prints the verdict as one line.

    python -m wspd_cl.device.probe_child REQUEST

REQUEST is JSON: "platform" and "device" ([index, name] each, as the parent lists them),
"headers", "builds" and "digest" (a probe.ProbeProgram), "function" ("module:function", called
with the cl.Device and the ProbeProgram, returning a probe.Usability). The verdict is printed
after probe.VERDICT_PREFIX as JSON {"usable": ..., "reason": ...}."""
from __future__ import annotations

import importlib
import json
import sys

import pyopencl as cl

from .probe import VERDICT_PREFIX, ProbeProgram, Usability


def verdict(request: dict) -> Usability:
    """The named function's verdict on the named device; not usable when the device is not
    where the parent saw it."""
    (p, platform_name), (d, device_name) = request["platform"], request["device"]
    platforms = cl.get_platforms()
    devices = platforms[p].get_devices() if p < len(platforms) else []
    if d >= len(devices) or (platforms[p].name, devices[d].name) != (platform_name, device_name):
        return Usability(False, f"its probe did not find it at {p}:{d}")
    module, _, name = request["function"].partition(":")
    program = ProbeProgram(tuple(request["headers"]), tuple(tuple(b) for b in request["builds"]),
                           request["digest"])
    return getattr(importlib.import_module(module), name)(devices[d], program)


def main(argv: list[str]) -> None:
    result = verdict(json.loads(argv[0]))
    print(VERDICT_PREFIX + json.dumps({"usable": result.usable, "reason": result.reason}),
          flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
