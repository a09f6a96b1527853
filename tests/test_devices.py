"""Devices that cannot build kernels are found before use, said plainly, and passed over.

A CPU newer than PyPI's PoCL knows (AMD Zen 5) makes every PoCL build fail; the failure is
simulated here on every machine by a build option PoCL rejects, added to PoCL's builds only
(device.platform_build_options, which the probe and every kernel build share)."""
import time

import numpy as np
import pytest

import wspd_cl.device.opencl as device_module
import wspd_cl.device.probe as probe_module
from conftest import SCENES, device_choice, devices_under_test, exit_code, messages
from wspd_cl.device.opencl import list_devices, select_device, select_devices
from wspd_cl.base.errors import UserError
from wspd_cl.images.files import read_image

CORNELL = str(SCENES / "cornell_box.toml")
REJECTED = ["-target-cpu", "generic"]     # what PoCL on Zen 5 does to itself, as an option


@pytest.fixture
def broken_pocl(monkeypatch):
    """PoCL's builds fail (as on a CPU its LLVM does not know); the devices of other runtimes
    are untouched. Returns the usable devices that remain."""
    monkeypatch.delenv("WSPD_CL_DEVICE", raising=False)
    real = device_module.platform_build_options
    monkeypatch.setattr(device_module, "platform_build_options",
                        lambda d: real(d) + (REJECTED if "portable" in d.platform.name.lower()
                                             else []))
    if not any(i.is_pocl for i in list_devices()):
        pytest.skip("no PoCL device to break")
    return [i for i in list_devices() if i.usability.usable]


def test_every_tested_device_passes_the_probe():
    """The probe builds and runs on every device the suite tests; a passed-over device has a
    one-line reason."""
    assert devices_under_test(), device_choice()
    for info in devices_under_test():
        assert info.usability == probe_module.Usability(True)
    for info, why in device_choice()[1]:
        assert why and "\n" not in why


def test_the_probe_is_asked_once_per_device_and_options(monkeypatch):
    info = devices_under_test()[0]      # (chosen before the probe is counted)
    calls = []
    real = probe_module.probe
    monkeypatch.setattr(probe_module, "_results", {})
    monkeypatch.setattr(probe_module, "probe", lambda d, o: calls.append(o) or real(d, o))
    for _ in range(3):
        assert info.usability.usable
    assert len(calls) == 1
    assert probe_module.usability(info.device, ("-DWSPD_CL_PROBE_TEST=1",)).usable
    assert len(calls) == 2


def test_a_probe_that_hangs_is_bounded(monkeypatch):
    device = devices_under_test()[0].device
    monkeypatch.setattr(probe_module, "_results", {})
    monkeypatch.setattr(probe_module, "probe", lambda d, o: time.sleep(30))
    start = time.perf_counter()
    result = probe_module.usability(device, (), timeout_s=0.3)
    assert time.perf_counter() - start < 5
    assert not result.usable and result.reason == "its probe did not finish in 0.3 s"


def test_a_device_that_computes_wrongly_is_not_usable(monkeypatch):
    device = devices_under_test()[0].device
    monkeypatch.setattr(probe_module, "PROBE_SOURCE",
                        probe_module.PROBE_SOURCE.replace("2.0f * (float)i", "3.0f * (float)i"))
    result = probe_module.probe(device)
    assert not result.usable and "item 1 wrote 4, not 3" in result.reason, result


def test_the_build_log_first_line_is_the_reason():
    text = ("clBuildProgram failed: BUILD_PROGRAM_FAILURE - clBuildProgram failed: "
            "BUILD_PROGRAM_FAILURE\n\nBuild on <pyopencl.Device 'pthread-AMD EPYC' on 'Portable "
            "Computing Language' at 0x1>:\n\nwarning: ignored\nerror: unknown target CPU "
            "'generic'\nnote: valid "
            "target CPU values are: ...\n(options: -I /x)")
    assert probe_module.build_error_line(RuntimeError(text)) == "error: unknown target CPU 'generic'"
    assert probe_module.build_error_line(RuntimeError("  no log  \nmore")) == "no log"
    log = "clBuildProgram failed\nBuild on <device>:\n\nInvalid build option: -x\n(options: -x)"
    assert probe_module.build_error_line(RuntimeError(log)) == "Invalid build option: -x"


def test_a_broken_pocl_is_not_usable_with_the_build_log_as_reason(broken_pocl):
    for info in list_devices():
        if info.is_pocl:
            assert not info.usability.usable
            assert info.usability.reason == "cannot build kernels: Invalid build option: -target-cpu"
        else:
            assert info.usability == probe_module.Usability(True)


def test_devices_lists_why_pocl_is_not_used(broken_pocl, capsys):
    assert exit_code(["devices"]) == 0
    out = capsys.readouterr().out.splitlines()
    pocl = [ln for ln in out if "Portable Computing Language" in ln]
    assert pocl and all("not usable" in ln and "Invalid build option: -target-cpu" in ln
                        and "[default]" not in ln for ln in pocl)
    default = [ln for ln in out if "[default]" in ln]
    assert len(default) == (1 if broken_pocl else 0)
    if broken_pocl:
        assert broken_pocl[0].spec in default[0] and " usable " in default[0]


def test_the_default_passes_a_broken_pocl_over_and_says_so(broken_pocl, tmp_path, capsys):
    """The render takes the first usable device, with one line on stderr naming the device
    passed over, why, and the one taken; with no usable device, a one-line error, exit 2."""
    out = tmp_path / "c.png"
    code = exit_code(["render", CORNELL, "-o", str(out), "--resolution", "16x16", "--vpls", "64"])
    err = capsys.readouterr().err
    if not broken_pocl:
        assert code == 2 and not out.exists()
        assert len(messages(err)) == 1 and "no OpenCL device can run" in err and "pocl-opencl-icd" in err
        return
    assert code == 0, err
    notes = [ln for ln in err.splitlines() if "passed over" in ln]
    assert len(notes) == 1 and "Invalid build option" in notes[0]
    assert f"using {broken_pocl[0].label}" in notes[0]
    assert np.isfinite(read_image(out)).all()


def test_naming_a_broken_pocl_is_one_line_and_exit_2(broken_pocl, tmp_path, capsys):
    out = tmp_path / "c.png"
    assert exit_code(["render", CORNELL, "-o", str(out), "--resolution", "16x16", "--vpls", "64",
                      "--device", "pocl"]) == 2
    err = capsys.readouterr().err
    assert len(messages(err)) == 1 and "Traceback" not in err
    assert "--device pocl:" in err and "Portable Computing Language" in err
    assert "Invalid build option: -target-cpu" in err
    assert "pocl-opencl-icd" in err and "intel-opencl-rt" in err
    assert not out.exists()
    with pytest.raises(UserError, match="cannot build kernels"):
        select_device(next(i.spec for i in list_devices() if i.is_pocl))


def test_device_all_takes_the_usable_devices_and_names_the_others(broken_pocl, tmp_path, capsys):
    if not broken_pocl:
        with pytest.raises(UserError, match="no OpenCL device can run"):
            select_devices("all")
        return
    with pytest.warns(device_module.DeviceWarning, match="--device all: passed over .*target-cpu"):
        assert [i.spec for i in select_devices("all")] == [i.spec for i in broken_pocl]
    out = tmp_path / "c.png"
    assert exit_code(["render", CORNELL, "-o", str(out), "--resolution", "16x16", "--vpls", "64",
                      "--device", "all", "-q"]) == 0
    assert out.is_file()


def test_the_quick_bench_runs_with_a_broken_pocl(broken_pocl, tmp_path, capsys):
    """The bench (its ray section, which runs on every device, included) on the usable devices,
    naming PoCL as passed over; one scene and method keep it short."""
    if not broken_pocl:
        pytest.skip("no device but PoCL: nothing to bench on")
    page = tmp_path / "r.md"
    assert exit_code(["bench", CORNELL, "--quick", "--methods", "lightcuts", "--growth-vpls", "0",
                      "--peer-rays", "2000", "-o", str(page), "--cache", str(tmp_path / "c")]) == 0
    err = capsys.readouterr().err
    assert "passed over" in err and "target-cpu" in err
    text = page.read_text()
    assert broken_pocl[0].name in text and "Portable Computing Language" not in text


def test_with_pypis_pocl_broken_another_pocl_is_the_default(monkeypatch, capsys):
    """PyPI's PoCL broken and another PoCL (Debian's, which .ci/run installs) usable: the default
    and `--device pocl` are that PoCL, with one line naming PyPI's as passed over."""
    monkeypatch.delenv("WSPD_CL_DEVICE", raising=False)
    bundled = device_module.bundled_pocl_version()
    pocls = [i for i in list_devices() if i.is_pocl]
    others = [i for i in pocls if device_module.pocl_version(i.device.platform.version) != bundled
              and i.usability.usable]
    if bundled is None or len(others) == len(pocls) or not others:
        pytest.skip(f"needs PyPI's PoCL and another usable PoCL; found "
                    f"{[(i.label, i.usability.reason) for i in pocls]}")
    real = device_module.platform_build_options
    monkeypatch.setattr(device_module, "platform_build_options", lambda d: real(d) + (
        REJECTED if device_module.pocl_version(d.platform.version) == bundled else []))
    with pytest.warns(device_module.DeviceWarning, match="passed over .*target-cpu.*; using") as w:
        chosen = select_device(None)
    assert chosen.spec == others[0].spec and len(w) == 1
    assert select_device("pocl").spec == others[0].spec
