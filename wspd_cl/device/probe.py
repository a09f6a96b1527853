"""Whether an OpenCL device can build and run kernels at all, found before it is used.

A runtime can list a device and still build nothing on it: PyPI's PoCL 3.0 (LLVM 14) asks its
LLVM for the host CPU's name, gets ``generic`` on a CPU newer than that LLVM (AMD Zen 5), and
clang rejects ``-target-cpu generic`` at every build (PoCL issue 1049). The probe builds a small
program with the options every wspd-cl build takes, runs it, and checks what it wrote. Its answer
is kept for the process, keyed by platform, device, driver version and options; a probe that does
not finish within its time limit counts as not usable and is abandoned (its thread is a daemon),
so a hung runtime cannot hang the command line.
"""
from __future__ import annotations

import threading
import warnings
from dataclasses import dataclass

import numpy as np

import pyopencl as cl

PROBE_SOURCE = r"""
__kernel void probe(__global float *out, const uint n)
{
    const uint i = get_global_id(0);
    if (i < n)
        out[i] = 2.0f * (float)i + 1.0f;
}
"""
PROBE_ITEMS = 64          # work-items the probe runs; out[i] must be 2 i + 1
PROBE_TIMEOUT_S = 60.0    # a cold PoCL build of it takes about 1 s on two cores


@dataclass(frozen=True)
class Usability:
    """A device's probe result: usable, or not with a one-line reason (the build log's first
    line, or the error the run raised)."""
    usable: bool
    reason: str = ""


_results: dict[tuple, Usability] = {}
_lock = threading.Lock()


def device_key(device: cl.Device, options: tuple[str, ...]) -> tuple:
    """What the probe's answer depends on: platform, device, driver version, build options."""
    platform = device.platform
    return (platform.name.strip(), platform.version.strip(), device.name.strip(),
            device.driver_version.strip(), tuple(options))


def usability(device: cl.Device, options: tuple[str, ...] = (),
              timeout_s: float = PROBE_TIMEOUT_S) -> Usability:
    """Whether device builds (with options) and runs the probe program; once per process per
    device_key. Waits at most timeout_s seconds."""
    key = device_key(device, options)
    with _lock:
        if key in _results:
            return _results[key]
    box: list[Usability] = []
    worker = threading.Thread(target=lambda: box.append(probe(device, options)), daemon=True,
                              name=f"wspd-cl probe of {device.name.strip()}")
    worker.start()
    worker.join(timeout_s)
    result = box[0] if box else Usability(False, f"its probe did not finish in {timeout_s:g} s")
    with _lock:
        _results[key] = result
    return result


def probe(device: cl.Device, options: tuple[str, ...] = ()) -> Usability:
    """Build the probe program on device with options, run it, check its output."""
    try:
        context = cl.Context([device])
        try:
            with warnings.catch_warnings():     # warnings in a build log are not errors
                warnings.simplefilter("ignore", cl.CompilerWarning)
                program = cl.Program(context, PROBE_SOURCE).build(options=list(options))
        except Exception as exc:        # RuntimeError (build failure), LogicError (options), ...
            return Usability(False, "cannot build kernels: " + build_error_line(exc))
        queue = cl.CommandQueue(context)
        out = cl.Buffer(context, cl.mem_flags.WRITE_ONLY, size=PROBE_ITEMS * 4)
        program.probe(queue, (PROBE_ITEMS,), None, out, np.uint32(PROBE_ITEMS))
        got = np.empty(PROBE_ITEMS, dtype=np.float32)
        cl.enqueue_copy(queue, got, out)
        queue.finish()
    except Exception as exc:
        return Usability(False, "cannot run kernels: " + (one_line(str(exc)) or type(exc).__name__))
    expected = 2.0 * np.arange(PROBE_ITEMS, dtype=np.float32) + 1.0
    if not np.array_equal(got, expected):
        bad = int(np.flatnonzero(got != expected)[0])
        return Usability(False, f"runs kernels wrongly (the probe's item {bad} wrote "
                         f"{float(got[bad]):g}, not {float(expected[bad]):g})")
    return Usability(True)


def build_error_line(exc: Exception) -> str:
    """The first error line of a failed build's log (pyopencl puts the log after a 'Build on
    <device>:' line), else the log's first line, else the first line of the error."""
    lines = [ln.strip() for ln in str(exc).splitlines()]
    for i, line in enumerate(lines):
        if line.startswith("Build on "):
            log = [ln for ln in lines[i + 1:] if ln and not ln.startswith("(options:")]
            if log:
                return one_line(next((ln for ln in log if "error" in ln.lower()), log[0]))
    return one_line(str(exc)) or type(exc).__name__


def one_line(text: str, limit: int = 200) -> str:
    """text's first non-empty line, whitespace collapsed, at most limit characters."""
    first = next((ln for ln in text.splitlines() if ln.strip()), "")
    first = " ".join(first.split())
    return first if len(first) <= limit else first[:limit - 3] + "..."
