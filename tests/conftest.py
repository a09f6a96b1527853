"""Device-parametrised fixtures in pyopencl's style: `ctx_factory` runs a test once per test
device: one usable PoCL device (PyPI's where it can build, as the default is chosen) and every
usable device of the other runtimes (Intel's), never two PoCLs at once. Devices that cannot
build or run kernels (wspd_cl.device.probe) are passed over and named, with the reason, in pytest's
header and in its summary (which -q keeps).
PYOPENCL_TEST narrows the candidates as in pyopencl (e.g. PYOPENCL_TEST=intel)."""
import functools
import os
import re
import sys
from pathlib import Path

import pytest

import pyopencl as cl
from wspd_cl.device.opencl import list_devices, preference_order, register_pip_runtimes

register_pip_runtimes()     # pip-installed OpenCL runtimes visible before pyopencl lists devices

sys.path.insert(0, str(Path(__file__).parent))   # numpy references beside the tests

ROOT = Path(__file__).resolve().parent.parent
SCENES = ROOT / "scenes"


@functools.cache
def device_choice():
    """(tested, passed over): the DeviceInfos the device-parametrised tests run on, and
    (DeviceInfo, reason) for every other device."""
    infos = list_devices()
    if os.environ.get("PYOPENCL_TEST"):
        from pyopencl.tools import get_test_platforms_and_devices
        chosen = {d.int_ptr for _, devices in get_test_platforms_and_devices() for d in devices}
        skipped = [(i, "not named by PYOPENCL_TEST") for i in infos if i.device.int_ptr not in chosen]
        infos = [i for i in infos if i.device.int_ptr in chosen]
    else:
        skipped = []
    pocl = next((i for i in preference_order(infos) if i.is_pocl and i.usability.usable), None)
    tested = []
    for info in infos:
        if not info.usability.usable:
            skipped.append((info, info.usability.reason))
        elif info.is_pocl and info is not pocl:
            skipped.append((info, f"another PoCL, {pocl.spec}, is tested"))
        else:
            tested.append(info)
    return tested, skipped


def devices_under_test():
    """The DeviceInfos the device-parametrised tests run on."""
    return device_choice()[0]


def pocl_under_test():
    """The PoCL device the tests run on; a test that names PoCL skips, saying why, without one."""
    tested, skipped = device_choice()
    pocl = next((i for i in tested if i.is_pocl), None)
    if pocl is None:
        why = "; ".join(f"{i.label}: {r}" for i, r in skipped if i.is_pocl) or "none found"
        pytest.skip(f"needs a usable PoCL device ({why}); apt-get install pocl-opencl-icd")
    return pocl


class ContextFactory:
    """ctx_factory's value: the context of one device, made once per test process and shared by
    the tests (pyopencl's own makes a context per call after a full garbage collection, about
    60 ms a test here; one context per device also keeps the runtimes' context count at one)."""
    _contexts: dict[int, cl.Context] = {}

    def __init__(self, device: cl.Device):
        self.device = device

    def __call__(self) -> cl.Context:
        key = self.device.int_ptr
        if key not in self._contexts:
            self._contexts[key] = cl.Context([self.device])
        return self._contexts[key]

    def __str__(self) -> str:      # no address, so that xdist's workers collect the same ids
        return f"<context factory for {self.device.name.strip()} on {self.device.platform.name.strip()}>"


def pytest_generate_tests(metafunc):
    if "ctx_factory" in metafunc.fixturenames:
        factories = [ContextFactory(i.device) for i in devices_under_test()]
        metafunc.parametrize("ctx_factory", factories, ids=[str(f) for f in factories])


def device_report() -> list[str]:
    """The devices tested and those passed over, with the reasons: one line each."""
    tested, skipped = device_choice()
    lines = ["wspd-cl test devices: " + (", ".join(i.label for i in tested) or "none")]
    return lines + [f"wspd-cl passed over {i.label}: {why}" for i, why in skipped]


def pytest_configure(config):
    device_choice()     # probed in every process before any test can monkeypatch the probe


def pytest_report_header(config):
    return device_report()


def pytest_terminal_summary(terminalreporter):
    terminalreporter.section("wspd-cl devices")
    for line in device_report():
        terminalreporter.write_line(line)


DEVICE_NOTE = re.compile(r"wspd-cl: warning: (\S.*: )?passed over ")


def messages(err: str) -> list[str]:
    """The lines of a command's stderr but its notes of devices passed over, which a machine
    whose default leaves a PoCL that cannot build (for Intel's runtime) prints once before a
    command's own output (docs/devices.md)."""
    return [ln for ln in err.strip().splitlines() if not DEVICE_NOTE.match(ln)]


def exit_code(args):
    """wspd_cl.cli.main()'s exit status, whether it returns it or argparse exits."""
    from wspd_cl.cli import main
    try:
        return main(args)
    except SystemExit as exc:
        return exc.code


_DEVICES: dict[int, object] = {}


@pytest.fixture
def dev(ctx_factory):
    """A wspd_cl Device (profiling queue, kernel cache) on the parametrised OpenCL device, made
    once per test process: its programs are built once, not once per test."""
    from wspd_cl.device.opencl import Device
    context = ctx_factory()
    key = context.int_ptr
    if key not in _DEVICES:
        _DEVICES[key] = Device(context)
    return _DEVICES[key]
