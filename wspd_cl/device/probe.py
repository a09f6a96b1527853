"""Whether an OpenCL device can build and run kernels at all, found before it is used.

A runtime can list a device and still build nothing on it: PyPI's PoCL 3.0 (LLVM 14) asks its
LLVM for the host CPU's name, gets ``generic`` on a CPU newer than that LLVM (AMD Zen 5), and
clang rejects ``-target-cpu generic`` at every build (PoCL issue 1049). The probe builds a
program that includes every header of the real kernels (kernels/include/*.h), once per build
variant it is given (ProbeProgram: the options of every wspd-cl build, with no variant flag and
with every one), runs its tiny kernel, and checks what it wrote: 2 i + 1 and the headers'
Philox draws (rng.h), against numpy.

It runs in a child process (wspd_cl.device.probe_child), killed when it does not answer within
its time limit: pyopencl holds the GIL in clGetPlatformIDs, clCreateContext,
clCreateCommandQueue and clEnqueueNDRangeKernel, so a runtime that hangs there would hang a
thread of this process, and the command with it. Measured on two loaded cores (AMD EPYC, PyPI's
PoCL 3.0, Intel's CPU runtime 2026.2): a probe costs 0.9-1.0 s (Intel) and 1.6-2.3 s (PoCL)
with PoCL's and pyopencl's build caches empty, 0.4-0.6 s with them warm (nearly all of it the
child's start: Python, pyopencl, the platforms listed), and 1-2 ms once its verdict is in the
cache file (0.5 ms in the process).

Verdicts are kept for the process and, across processes, in a JSON file (probe_cache_path:
$WSPD_CL_PROBE_CACHE, else $XDG_CACHE_HOME/wspd-cl/probes.json or ~/.cache/wspd-cl/probes.json),
keyed by platform, device, driver and platform version, the builds' options, the headers and
a digest of their contents, and the probe function. A verdict the probe did not give (its time
limit ran out, its process died) is kept for the process only: a loaded machine or a lost
child says nothing lasting about the device.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import pyopencl as cl

from ..base.rng import uniform4
from .atomic_files import replace_file

# wspd_query.h is included by a file that first defines what a cluster query visits; the probe
# defines the least such pair so that the header builds here as it does in wspd.cl.
PROBE_PREAMBLE = """typedef struct { int visits; } VisitState;
inline void visit(VisitState *st, int node) { ++st->visits; }
"""
PROBE_KERNEL = r"""
__kernel void probe(__global float4 *out, const uint n)
{
    const uint i = get_global_id(0);
    if (i < n) {
        const float4 u = uniform4(PROBE_SEED, PROBE_STREAM, i, 1u, 2u);
        out[i] = (float4)(2.0f * (float)i + 1.0f, u.x, u.y, u.z);
    }
}
"""
PROBE_ITEMS = 64          # work-items the probe runs
PROBE_SEED, PROBE_STREAM = 12345, 0x50524F42     # its draws: uniform4(seed, stream, i, 1, 2)
PROBE_TIMEOUT_S = 60.0    # a cold probe takes 1-2.3 s on two loaded cores
PROBE_FUNCTION = "wspd_cl.device.probe:probe"    # what the child runs (module:function)
CACHE_ENTRIES = 64        # verdicts the cache file keeps, the newest
VERDICT_PREFIX = "wspd-cl probe verdict: "       # the child's answer, one line on its stdout


@dataclass(frozen=True)
class Usability:
    """A device's probe result: usable, or not with a one-line reason (the build log's first
    line, or the error the run raised)."""
    usable: bool
    reason: str = ""


@dataclass(frozen=True)
class ProbeProgram:
    """What the probe builds: the headers it includes (names in the first -I folder), the
    options of each build (one build per variant), and a digest of the headers' contents (for
    the cache's key)."""
    headers: tuple[str, ...]
    builds: tuple[tuple[str, ...], ...]
    digest: str

    @property
    def source(self) -> str:
        """The probe's OpenCL source: the headers, then its kernel."""
        includes = "".join(f'#include "{h}"\n' for h in self.headers)
        return (PROBE_PREAMBLE + includes + f"#define PROBE_SEED {PROBE_SEED}u\n"
                f"#define PROBE_STREAM {PROBE_STREAM}u\n" + PROBE_KERNEL)


_results: dict[tuple, Usability] = {}
_lock = threading.Lock()


def device_key(device: cl.Device, program: ProbeProgram, function: str = PROBE_FUNCTION) -> tuple:
    """What the probe's answer depends on: platform, device, driver version, what it builds and
    the function that probes."""
    platform = device.platform
    return (platform.name.strip(), platform.version.strip(), device.name.strip(),
            device.driver_version.strip(), program.builds, program.headers, program.digest,
            function)


def usability(device: cl.Device, program: ProbeProgram, timeout_s: float = PROBE_TIMEOUT_S,
              function: str = PROBE_FUNCTION) -> Usability:
    """Whether device builds program and runs it correctly: kept for the process and in the
    cache file (probe_cache_path), else probed in a child process (probe_in_child) that is
    given timeout_s seconds. function: the probe the child runs ("module:function", called
    with the device and program; tests name their own)."""
    key = device_key(device, program, function)
    with _lock:
        if key in _results:
            return _results[key]
    name = cache_name(key)
    result = read_cache().get(name)
    if result is None:
        result, lasting = probe_in_child(device, program, timeout_s, function)
        if lasting:
            write_cache(name, result, f"{device.name.strip()} ({device.platform.name.strip()})")
    with _lock:
        _results[key] = result
    return result


def probe_in_child(device: cl.Device, program: ProbeProgram, timeout_s: float,
                   function: str = PROBE_FUNCTION) -> tuple[Usability, bool]:
    """(verdict, lasting): function's verdict on device, run in a child process (python -m
    wspd_cl.device.probe_child, in this process's environment, OCL_ICD_VENDORS included) that
    names the device by platform and device index and name; a child that has not answered in
    timeout_s seconds is killed with every process it started. lasting: the probe gave the
    verdict (False: it ran out of time or its process died without one)."""
    platforms = cl.get_platforms()
    p = platforms.index(device.platform)
    request = {"platform": [p, device.platform.name], "device":
               [platforms[p].get_devices().index(device), device.name],
               "headers": program.headers, "builds": program.builds, "digest": program.digest,
               "function": function}
    child = subprocess.Popen([sys.executable, "-m", "wspd_cl.device.probe_child",
                              json.dumps(request)], stdin=subprocess.DEVNULL,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             errors="replace", start_new_session=True)
    try:
        out, err = child.communicate(timeout=timeout_s)
    except BaseException as exc:     # timed out or interrupted: its process group goes
        with contextlib.suppress(ProcessLookupError):
            os.killpg(child.pid, signal.SIGKILL)
        child.communicate()
        if not isinstance(exc, subprocess.TimeoutExpired):
            raise
        return Usability(False, f"its probe did not finish in {timeout_s:g} s"), False
    answer = next((ln[len(VERDICT_PREFIX):] for ln in reversed(out.splitlines())
                   if ln.startswith(VERDICT_PREFIX)), None)
    if answer is None:
        status = (f"killed by {signal.Signals(-child.returncode).name}" if child.returncode < 0
                  else f"exit status {child.returncode}")
        last = one_line(next((ln for ln in reversed(err.splitlines()) if ln.strip()), ""))
        return Usability(False, f"its probe stopped without a verdict ({status}"
                         + (f": {last})" if last else ")")), False
    verdict = json.loads(answer)
    return Usability(bool(verdict["usable"]), str(verdict["reason"])), True


def probe(device: cl.Device, program: ProbeProgram) -> Usability:
    """Build program on device once per option set of its builds, run the first build's kernel
    and check its output (in this process: probe_in_child runs it in a child). The other builds
    differ in their -D flags only, which change the headers' functions and not the kernel, so
    they are built and not run (running one costs a PoCL code generation, 0.4 s)."""
    try:
        context = cl.Context([device])
        built = []
        for options in program.builds:
            try:
                with warnings.catch_warnings():     # warnings in a build log are not errors
                    warnings.simplefilter("ignore", cl.CompilerWarning)
                    built.append(cl.Program(context, program.source).build(options=list(options)))
            except Exception as exc:    # RuntimeError (build failure), LogicError (options), ...
                return Usability(False, "cannot build kernels: " + build_error_line(exc))
        queue = cl.CommandQueue(context)
        out = cl.Buffer(context, cl.mem_flags.WRITE_ONLY, size=PROBE_ITEMS * 16)
        built[0].probe(queue, (PROBE_ITEMS,), None, out, np.uint32(PROBE_ITEMS))
        got = np.empty((PROBE_ITEMS, 4), dtype=np.float32)
        cl.enqueue_copy(queue, got, out)
        queue.finish()
    except Exception as exc:
        return Usability(False, "cannot run kernels: " + (one_line(str(exc)) or type(exc).__name__))
    wrong = wrong_output(got)
    return Usability(False, f"runs kernels wrongly ({wrong})") if wrong else Usability(True)


def expected_output() -> np.ndarray:
    """What the probe's kernel writes: (PROBE_ITEMS, 4) float32, row i (2 i + 1, the first three
    of uniform4(PROBE_SEED, PROBE_STREAM, i, 1, 2))."""
    i = np.arange(PROBE_ITEMS, dtype=np.uint32)
    draws = uniform4(PROBE_SEED, PROBE_STREAM, i, 1, 2)
    return np.column_stack([2.0 * i.astype(np.float32) + 1.0, draws[:, :3]]).astype(np.float32)


def wrong_output(got: np.ndarray) -> str:
    """"" when got is expected_output(), else its first wrong value, said in words."""
    expected = expected_output()
    if np.array_equal(got, expected):
        return ""
    row, col = (int(k) for k in np.argwhere(got != expected)[0])
    what = "wrote" if col == 0 else f"drew (number {col})"
    return (f"the probe's item {row} {what} {float(got[row, col]):.9g}, not "
            f"{float(expected[row, col]):.9g}")


def probe_cache_path() -> Path:
    """The file of verdicts kept across processes: $WSPD_CL_PROBE_CACHE, else
    $XDG_CACHE_HOME/wspd-cl/probes.json (default ~/.cache/wspd-cl/probes.json)."""
    if os.environ.get("WSPD_CL_PROBE_CACHE"):
        return Path(os.environ["WSPD_CL_PROBE_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "wspd-cl" / "probes.json"


def cache_name(key: tuple) -> str:
    """A device_key's name in the cache file: a SHA-256 hex digest of it."""
    return hashlib.sha256(json.dumps(key).encode()).hexdigest()


def _cache_entries() -> dict[str, dict]:
    """The cache file's well-formed entries by name; none where it is missing or unreadable."""
    try:
        data = json.loads(probe_cache_path().read_text())
    except (OSError, ValueError):
        return {}
    if not isinstance(data, dict):
        return {}
    return {name: e for name, e in data.items() if isinstance(e, dict)
            and isinstance(e.get("usable"), bool) and isinstance(e.get("reason"), str)
            and isinstance(e.get("written"), (int, float))}


def read_cache() -> dict[str, Usability]:
    """The verdicts of the cache file by name (a damaged file or entry counts as absent)."""
    return {name: Usability(e["usable"], e["reason"]) for name, e in _cache_entries().items()}


def write_cache(name: str, result: Usability, label: str) -> None:
    """Add a verdict (of the device label) to the cache file, keeping the newest CACHE_ENTRIES:
    written to a temporary file beside it, then renamed over it, so that a reader sees the old
    file or the new one, never a part. A cache that cannot be written is left alone."""
    path = probe_cache_path()
    entries = _cache_entries()
    entries[name] = {"device": label, "usable": result.usable, "reason": result.reason,
                     "written": time.time()}
    newest = sorted(entries.items(), key=lambda kv: kv[1]["written"])[-CACHE_ENTRIES:]
    text = json.dumps(dict(newest), indent=1)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        replace_file(path, text)
    except OSError:
        return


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
