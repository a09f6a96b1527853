"""oclgrind as a validation device: every kernel on tiny inputs (tests/kernel_tour.py) under
oclgrind's simulator, which checks each memory access and looks for data races. oclgrind exits 0
even when it finds errors, so its log is read: any diagnostic in it fails the test. The outputs
must also match the same tour on PoCL (oclgrind ran our kernels, and ran them right).

Needs the `oclgrind` command (Debian: `apt-get install oclgrind`; .ci/run installs it)."""
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import devices_under_test
from kernel_tour import tour
from wspd_cl.device.opencl import KERNEL_DIR, Device, select_device
from wspd_cl.methods import METHOD_NAMES

OCLGRIND = shutil.which("oclgrind")
pytestmark = pytest.mark.skipif(OCLGRIND is None, reason="device oclgrind absent: no `oclgrind` "
                                "command (Debian: apt-get install oclgrind)")
TOUR = Path(__file__).parent / "kernel_tour.py"

BAD_KERNELS = """
__kernel void past_the_end(__global int *out) { int i = get_global_id(0); out[i + 1] = i; }
__kernel void racy(__global int *out) { out[0] = get_global_id(0); }
"""
BAD_PROGRAM = f"""
import numpy as np, pyopencl as cl
ctx = cl.Context([cl.get_platforms()[0].get_devices()[0]])
q = cl.CommandQueue(ctx)
prg = cl.Program(ctx, '''{BAD_KERNELS}''').build()
buf = cl.Buffer(ctx, cl.mem_flags.READ_WRITE, 64)
prg.past_the_end(q, (16,), None, buf)
prg.racy(q, (16,), (16,), buf)
q.finish()
"""


def under_oclgrind(args: list[str], log: Path, timeout: float = 900):
    """Run `python ARGS` under oclgrind with data-race detection; returns (the process, the
    headline of every diagnostic in its log, each with the name of the kernel it names in its
    "Kernel:" line, "" where none)."""
    env = dict(os.environ, PYOPENCL_NO_CACHE="1")        # source lines in the diagnostics
    for name in ("OCL_ICD_VENDORS", "WSPD_CL_DEVICE"):    # oclgrind is the only device there
        env.pop(name, None)
    # no limit on the diagnostics: those in pyopencl's own kernels must not mask ours
    proc = subprocess.run([OCLGRIND, "--data-races", "--max-errors", str(2**31 - 1), "--log",
                           str(log), sys.executable, *args],
                          env=env, capture_output=True, text=True, timeout=timeout)
    text = log.read_text() if log.exists() else ""
    found = []
    for ln in text.splitlines():
        if ln.strip() and not ln[0].isspace():
            found.append([ln, ""])
        elif found and not found[-1][1] and (m := re.match(r"\s+Kernel: (\w+)", ln)):
            found[-1][1] = m.group(1)
    return proc, [(headline, kernel) for headline, kernel in found]


def test_oclgrind_reports_bad_kernels(tmp_path):
    """The check can fail: a write past a buffer's end and a write-write race are reported."""
    proc, found = under_oclgrind(["-c", BAD_PROGRAM], tmp_path / "log", timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert any(f.startswith("Invalid write of size 4") and k == "past_the_end" for f, k in found), found
    assert any("data race" in f and k == "racy" for f, k in found), found


def test_every_kernel_is_clean_under_oclgrind(tmp_path):
    log, npz = tmp_path / "oclgrind.log", tmp_path / "tour.npz"
    proc, found = under_oclgrind([str(TOUR), str(npz)], log)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    every = {m for f in KERNEL_DIR.glob("*.cl")
             for m in re.findall(r"__kernel\s+void\s+(\w+)", f.read_text())}
    # ours: every diagnostic but those in pyopencl's own generated kernels (the scans and the
    # radix sort of the device-built trees and the VPL compaction: oclgrind reports read-write
    # races in pyopencl's scan_lev1 between its partial sums and the interval results, which
    # are pyopencl's to answer)
    ours = [(f, k) for f, k in found if k in every or not k]
    assert not ours, "oclgrind reported:\n" + "\n".join(f"{f} (kernel {k})" for f, k in ours[:30])
    got = dict(np.load(npz))
    assert "oclgrind" in str(got.pop("device")).lower()

    assert set(got.pop("kernels")) == every            # the tour ran every kernel there is

    assert all(got[f"cornell/{m}/batches"] == 2 for m in METHOD_NAMES)    # offsets exercised
    # the reference: the tests' PoCL, else (no PoCL builds here) the default device
    pocl = next((i for i in devices_under_test() if i.is_pocl), None)
    ref = tour(Device.open(pocl or select_device(None)))
    ref.pop("kernels")
    assert got.keys() == ref.keys()
    for key, want in ref.items():
        have = got[key]
        assert have.shape == want.shape, key
        if key.endswith("/image"):
            # -O0 against -O2 (contracted multiply-adds): a float tie between two clusters' bounds
            # may flip one cut decision (lightcuts at max-cut 16: 5 of 280 pixels, 1.7 % off);
            # wspd-tiles' check rays (--check-spacing 8) make more visibility decisions that a
            # grazing ray can flip, and a flip sends a whole node to finer sampling (96.1 % of
            # its pixels within 1e-3 measured, all within the 10 % below)
            close = np.isclose(have, want, rtol=1e-3, atol=1e-5 * np.abs(want).max()).all(axis=-1)
            assert close.mean() >= (0.95 if "/wspd-tiles/" in key else 0.97), (key, close.mean())
            # (wspd-tiles: a flipped pair or visibility decision moves a cluster for a whole
            # pixel node, one pixel 7.9 % off measured)
            rtol = 0.1 if "/wspd-tiles/" in key else 0.05
            np.testing.assert_allclose(have, want, rtol=rtol, atol=1e-5 * np.abs(want).max(),
                                       err_msg=key)
        elif key.endswith(("/vpl_position", "/node_bounds", "/pair_bounds", "/tile_estimates")):
            scale = np.abs(want[np.isfinite(want)]).max(initial=0.0)    # bounds may be inf
            np.testing.assert_allclose(have, want, rtol=1e-3, atol=1e-5 * scale, err_msg=key)
        elif key.endswith("/closest_t"):
            np.testing.assert_allclose(have, want, rtol=1e-4, err_msg=key)
        else:   # counts, cluster lists, hits: a float tie may flip one decision (per pixel for
            # a method's cluster counts: wspd-lit decides ~400 nodes a pixel against its
            # estimate, 96 % of its pixels agree; wspd-tiles decides for whole pixel nodes, so
            # one flip changes the counts of all the node's pixels: 88.9 % agree measured)
            per_item = (have == want) if key.endswith("/clusters") else \
                (have == want).all(axis=tuple(range(1, have.ndim)))
            # (against Intel's compiler, where no PoCL builds, wspd-lit's agree less: 86.8 %)
            least = 0.85 if "/wspd-tiles/" in key or pocl is None else 0.9
            assert per_item.mean() >= least, (key, per_item.mean())
