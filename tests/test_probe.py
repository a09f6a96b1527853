"""The probe (wspd_cl.device.probe): what it builds, the child process it runs in and its time
limit, and the verdicts it keeps across processes.

The probes the child runs in place of the real one are written by the tests into a module of
their own (PROBES), found through PYTHONPATH, and named by usability's function argument."""
import json
import os
import shutil
import time

import pytest

import wspd_cl.device.opencl as device_module
import wspd_cl.device.probe as probe_module
from conftest import devices_under_test
from wspd_cl.device.opencl import probe_program
from wspd_cl.device.probe import ProbeProgram, Usability, usability
from wspd_cl.device.variants import VARIANT_FLAGS

PROBES = '''
import os
import re
import signal
import sys

from wspd_cl.device.probe import Usability


def hold_the_gil(device, program):
    """Hours of catastrophic backtracking in one C call: the GIL is never released."""
    re.match(r"(a+)+$", "a" * 40 + "b")


def die(device, program):
    print("dying", file=sys.stderr, flush=True)
    os.kill(os.getpid(), signal.SIGKILL)


def describe(device, program):
    """What the child was given, in the reason."""
    return Usability(False, f"{device.name.strip()}|{len(program.builds)}|"
                     f"{os.environ.get('OCL_ICD_VENDORS')}|{os.environ.get('WSPD_CL_PROBE_TEST')}")
'''


@pytest.fixture
def own_process(tmp_path, monkeypatch):
    """A process of its own, as the probe sees it: nothing kept in this process, a cache file
    of its own (returned), and the tests' probes importable by the child."""
    (tmp_path / "test_probes.py").write_text(PROBES)
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))
    path = tmp_path / "probes.json"
    monkeypatch.setenv("WSPD_CL_PROBE_CACHE", str(path))
    monkeypatch.setattr(probe_module, "_results", {})
    return path


@pytest.fixture
def device():
    """The first test device (the child's tests: the runtime does not matter there)."""
    return devices_under_test()[0].device


@pytest.fixture
def each_device(ctx_factory):
    """Each test device in turn (the builds' tests)."""
    return ctx_factory.device


def test_a_probe_that_holds_the_gil_is_bounded(own_process, device):
    """pyopencl holds the GIL in clCreateContext and clEnqueueNDRangeKernel: a runtime hanging
    there held a probe thread's process whole. The child is killed at the time limit; the
    verdict is kept for this process only."""
    program = probe_program(device)
    start = time.perf_counter()
    result = usability(device, program, timeout_s=2, function="test_probes:hold_the_gil")
    assert time.perf_counter() - start < 30
    assert result == Usability(False, "its probe did not finish in 2 s")
    assert not own_process.exists()
    assert usability(device, program, timeout_s=2, function="test_probes:hold_the_gil") is result


def test_a_probe_whose_process_dies_is_not_usable_and_not_kept(own_process, device):
    result = usability(device, probe_program(device), function="test_probes:die")
    assert result == Usability(False, "its probe stopped without a verdict (killed by SIGKILL: "
                               "dying)")
    assert not own_process.exists()


def test_the_child_probes_the_device_in_this_environment(own_process, device, monkeypatch):
    monkeypatch.setenv("WSPD_CL_PROBE_TEST", "seen")
    result = usability(device, probe_program(device), function="test_probes:describe")
    assert result.reason == f"{device.name.strip()}|2|{os.environ.get('OCL_ICD_VENDORS')}|seen"


def test_a_verdict_is_read_by_the_next_process_without_probing(own_process, device, monkeypatch):
    calls = []
    real = probe_module.probe_in_child
    monkeypatch.setattr(probe_module, "probe_in_child",
                        lambda *args: calls.append(args) or real(*args))
    program = probe_program(device)
    assert usability(device, program) == Usability(True) and len(calls) == 1
    entries = json.loads(own_process.read_text())
    assert [e["device"] for e in entries.values()] == [
        f"{device.name.strip()} ({device.platform.name.strip()})"]
    monkeypatch.setattr(probe_module, "_results", {})      # the next process
    assert usability(device, program) == Usability(True) and len(calls) == 1
    monkeypatch.setattr(probe_module, "_results", {})      # a new header: a new key
    changed = ProbeProgram(program.headers, program.builds, "another digest")
    assert usability(device, changed) == Usability(True) and len(calls) == 2
    assert len(json.loads(own_process.read_text())) == 2


@pytest.mark.parametrize("text", ["{not json", "[1, 2]", '{"x": {"usable": "yes"}}', ""])
def test_a_damaged_cache_file_is_probed_past_and_rewritten(own_process, device, text):
    own_process.write_text(text)
    assert usability(device, probe_program(device)) == Usability(True)
    entries = json.loads(own_process.read_text())
    assert len(entries) == 1 and next(iter(entries.values()))["usable"] is True
    assert not list(own_process.parent.glob(".probes.json.*"))      # no temporary file left


def test_the_cache_file_keeps_the_newest_verdicts(own_process, monkeypatch):
    monkeypatch.setattr(probe_module, "CACHE_ENTRIES", 3)
    for k in range(5):
        probe_module.write_cache(f"key{k}", Usability(k % 2 == 0, f"reason {k}"), "dev")
    assert probe_module.read_cache() == {"key2": Usability(True, "reason 2"),
                                         "key3": Usability(False, "reason 3"),
                                         "key4": Usability(True, "reason 4")}


def test_the_probe_builds_every_header_with_every_variant(each_device):
    program = probe_program(each_device)
    headers = sorted(p.name for p in device_module.INCLUDE_DIR.glob("*.h"))
    assert list(program.headers) == headers and len(headers) >= 8
    assert all(f'#include "{h}"' in program.source for h in headers)
    plain, every = program.builds
    assert plain == device_module.base_build_options(each_device)
    assert every == plain + tuple(flag for flag, _, _ in VARIANT_FLAGS.values())


def copy_of_headers(tmp_path, monkeypatch, name, old, new):
    """kernels/include copied, with old replaced by new in the header name; the probe and every
    build read the copy."""
    include = tmp_path / "include"
    shutil.copytree(device_module.INCLUDE_DIR, include)
    text = (include / name).read_text()
    assert text.count(old) == 1, old
    (include / name).write_text(text.replace(old, new))
    monkeypatch.setattr(device_module, "INCLUDE_DIR", include)


def test_a_header_that_does_not_build_fails_the_probe(tmp_path, monkeypatch, each_device):
    """A compiler that builds a trivial kernel but not the kernels' headers is not usable."""
    copy_of_headers(tmp_path, monkeypatch, "common.h", "return 0.2126f * c.x",
                    "return undeclared_in_common * c.x")
    result = probe_module.probe(each_device, probe_program(each_device))
    assert not result.usable and result.reason.startswith("cannot build kernels: ")
    assert "undeclared_in_common" in result.reason, result


def test_a_variant_that_does_not_build_fails_the_probe(tmp_path, monkeypatch, each_device):
    """Code under a variant's -D flag (the cut-outs' traversal) is built by the probe too."""
    copy_of_headers(tmp_path, monkeypatch, "bvh.h", "int k = texel_offset(mask, x, y);",
                    "int k = undeclared_under_cutouts;")
    program = probe_program(each_device)
    plain = ProbeProgram(program.headers, program.builds[:1], program.digest)
    assert probe_module.probe(each_device, plain) == Usability(True)
    result = probe_module.probe(each_device, program)
    assert not result.usable and "undeclared_under_cutouts" in result.reason, result


def test_the_shared_constants_are_needed_by_the_probe(monkeypatch, each_device):
    monkeypatch.setattr(device_module, "build_defines", lambda: [])
    result = probe_module.probe(each_device, probe_program(each_device))
    assert not result.usable and "kernel_constants.py" in result.reason, result


def test_a_device_whose_draws_are_wrong_is_not_usable(monkeypatch, each_device):
    """The kernel's Philox draws (rng.h) are checked against numpy's (base/rng.py)."""
    monkeypatch.setattr(probe_module, "PROBE_KERNEL",
                        probe_module.PROBE_KERNEL.replace("i, 1u, 2u", "i, 1u, 3u"))
    result = probe_module.probe(each_device, probe_program(each_device))
    assert not result.usable and result.reason.startswith(
        "runs kernels wrongly (the probe's item 0 drew (number 1) "), result
