"""Devices that cannot build kernels are found before use, said plainly, and passed over.

A CPU newer than PyPI's PoCL knows (AMD Zen 5) makes every PoCL build fail; the failure is
simulated here on every machine by a build option PoCL rejects, added to PoCL's builds only
(device.platform_build_options, which the probe and every kernel build share). A build that
fails after a passing probe is simulated by a kernel file that refuses to build under a -D flag
the probe's program ignores. The ICD folder that makes pip's Intel runtime visible is written
from a fake system folder."""
import os
import shutil
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import wspd_cl.device.opencl as device_module
import wspd_cl.device.probe as probe_module
from conftest import SCENES, device_choice, devices_under_test, exit_code, messages
from wspd_cl.device.opencl import (DeviceWarning, list_devices, open_devices, probe_program,
                                   select_device, select_devices, write_icd_folder)
from wspd_cl.base.errors import UserError
from wspd_cl.images.files import read_image

CORNELL = str(SCENES / "cornell_box.toml")
REJECTED = ["-target-cpu", "generic"]     # what PoCL on Zen 5 does to itself, as an option


@pytest.fixture(autouse=True)
def probe_cache(tmp_path, monkeypatch):
    """A cache file of the probe's verdicts for each test (its path), so that the verdicts of
    the broken builds below stay out of the user's."""
    path = tmp_path / "probes.json"
    monkeypatch.setenv("WSPD_CL_PROBE_CACHE", str(path))
    return path


@pytest.fixture
def broken_pocl(monkeypatch):
    """PoCL's builds fail (as on a CPU its LLVM does not know); the devices of other runtimes
    are untouched. Returns the usable devices that remain."""
    monkeypatch.delenv("WSPD_CL_DEVICE", raising=False)
    monkeypatch.setattr(device_module, "_said", set())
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
    monkeypatch.setattr(probe_module, "_results", {})
    calls = []
    real = probe_module.probe_in_child
    monkeypatch.setattr(probe_module, "probe_in_child",
                        lambda d, p, *rest: calls.append(p) or real(d, p, *rest))
    for _ in range(3):
        assert info.usability.usable
    assert len(calls) == 1
    program = probe_program(info.device)
    other = probe_module.ProbeProgram(program.headers, program.builds[:1], program.digest)
    assert probe_module.usability(info.device, other).usable
    assert len(calls) == 2


def test_a_device_that_computes_wrongly_is_not_usable(monkeypatch):
    device = devices_under_test()[0].device
    monkeypatch.setattr(probe_module, "PROBE_KERNEL",
                        probe_module.PROBE_KERNEL.replace("2.0f * (float)i", "3.0f * (float)i"))
    result = probe_module.probe(device, probe_program(device))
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


def test_with_pypis_pocl_broken_another_pocl_is_the_default(monkeypatch):
    """PyPI's PoCL broken and another PoCL (Debian's, which .ci/run installs) usable: the default
    and `--device pocl` are that PoCL, without a word (the default is a PoCL as expected;
    `wspd-cl devices` says why PyPI's is not taken); verbose names PyPI's as passed over."""
    monkeypatch.delenv("WSPD_CL_DEVICE", raising=False)
    monkeypatch.setattr(device_module, "_said", set())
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
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeviceWarning)
        assert select_device(None).spec == others[0].spec
    assert select_device("pocl").spec == others[0].spec
    with pytest.warns(DeviceWarning, match="passed over .*target-cpu.*; using") as w:
        assert select_device(None, verbose=True).spec == others[0].spec
    assert len(w) == 1


@pytest.fixture
def pocl_after_a_broken_device(monkeypatch):
    """The order of the default turned round (PoCL last) and every device but PoCL's unusable:
    the default passes devices over and still lands on a PoCL. Returns that PoCL."""
    monkeypatch.delenv("WSPD_CL_DEVICE", raising=False)
    monkeypatch.setattr(device_module, "_said", set())
    real_order, real_usability = device_module.preference_order, device_module.DeviceInfo.usability
    monkeypatch.setattr(device_module, "preference_order", lambda d: real_order(d)[::-1])
    broken = probe_module.Usability(False, "is broken")
    monkeypatch.setattr(device_module.DeviceInfo, "usability",
                        property(lambda i: real_usability.fget(i) if i.is_pocl else broken))
    infos = list_devices()
    pocl = next((i for i in real_order(infos)[::-1] if i.is_pocl and i.usability.usable), None)
    if pocl is None or all(i.is_pocl for i in infos):
        pytest.skip("needs a usable PoCL and a device of another runtime")
    return pocl


@pytest.mark.parametrize("choose", [
    lambda **kw: select_device(None, **kw).device,
    lambda **kw: open_devices(None, ("trace.cl",), **kw)[0].context.devices[0]],
    ids=["select_device", "open_devices"])
def test_the_default_is_quiet_where_it_takes_a_pocl(pocl_after_a_broken_device, choose):
    """Passing devices over for a PoCL is said with verbose only, and once a process."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeviceWarning)
        assert choose() == pocl_after_a_broken_device.device
    with pytest.warns(DeviceWarning, match="^passed over .*, which is broken; using .*Portable"
                      ) as w:
        assert choose(verbose=True) == pocl_after_a_broken_device.device
    assert len(w) == 1
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeviceWarning)
        assert choose(verbose=True) == pocl_after_a_broken_device.device


def test_leaving_pocl_is_said_without_verbose_and_once(broken_pocl):
    if not broken_pocl:
        pytest.skip("no device but PoCL")
    with pytest.warns(DeviceWarning, match="^passed over .*target-cpu.*; using") as w:
        for _ in range(2):
            assert select_device(None).spec == broken_pocl[0].spec
    assert len(w) == 1


BREAK_FLAG = "-DWSPD_CL_TEST_BREAK_BUILD"


@pytest.fixture
def pocl_builds_fail(tmp_path, monkeypatch):
    """brute.cl refuses to build under BREAK_FLAG, which PoCL's builds (and only those) take: the
    probe, whose program holds no such check, passes there. Returns (PoCL, the usable devices
    of other runtimes)."""
    monkeypatch.delenv("WSPD_CL_DEVICE", raising=False)
    monkeypatch.setattr(device_module, "_said", set())
    kernels = tmp_path / "kernels"
    shutil.copytree(device_module.KERNEL_DIR, kernels)
    brute = kernels / "brute.cl"
    brute.write_text("#ifdef WSPD_CL_TEST_BREAK_BUILD\n#error broken on purpose\n#endif\n"
                     + brute.read_text())
    monkeypatch.setattr(device_module, "KERNEL_DIR", kernels)
    real = device_module.platform_build_options
    monkeypatch.setattr(device_module, "platform_build_options",
                        lambda d: real(d) + ([BREAK_FLAG] if "portable" in d.platform.name.lower()
                                             else []))
    infos = [i for i in list_devices() if i.usability.usable]
    pocl = next((i for i in device_module.preference_order(infos) if i.is_pocl), None)
    others = [i for i in infos if not i.is_pocl]
    if pocl is None or not others:
        pytest.skip("needs a usable PoCL and a usable device of another runtime")
    return pocl, others


def opened_on(devices) -> list[str]:
    return [f"{d.context.devices[0].name.strip()} ({d.context.devices[0].platform.name.strip()})"
            for d in devices]


def test_the_default_passes_over_a_device_whose_kernels_do_not_build(pocl_builds_fail):
    """The probe passes PoCL, its build of brute.cl fails: the default is the next usable device,
    its kernels built in the variant asked for, and the note names PoCL and the build's error."""
    pocl, others = pocl_builds_fail
    with pytest.warns(DeviceWarning) as w:
        devices = open_devices(None, ("brute.cl",), {"cutouts": True})
    assert opened_on(devices) == [f"{others[0].name} ({others[0].platform})"]
    assert "brute.cl" in devices[0].with_variant(cutouts=True).programs._programs
    assert len(w) == 1
    note = str(w[0].message)
    assert note.startswith(f"passed over {pocl.label}, which cannot build kernels: ")
    assert "broken on purpose" in note and "(brute.cl)" in note
    assert note.endswith(f"; using {others[0].label}") and "\n" not in note


def test_a_named_device_whose_kernels_do_not_build_stops_the_command(pocl_builds_fail,
                                                                     monkeypatch):
    pocl, _ = pocl_builds_fail
    with pytest.raises(UserError, match="^kernel build of brute.cl failed on .*broken on purpose"):
        open_devices(pocl.spec, ("brute.cl",))
    monkeypatch.setenv("WSPD_CL_DEVICE", "pocl")
    with pytest.raises(UserError, match="^kernel build of brute.cl failed on .*broken on purpose"):
        open_devices(None, ("brute.cl",))


def test_device_all_passes_over_a_device_whose_kernels_do_not_build(pocl_builds_fail):
    pocl, others = pocl_builds_fail
    with pytest.warns(DeviceWarning, match=r"^--device all: passed over .*cannot build kernels: "
                      r".*broken on purpose.*\(brute\.cl\)$") as w:
        devices = open_devices("all", ("brute.cl",))
    assert opened_on(devices) == [f"{i.name} ({i.platform})" for i in others] and len(w) == 1


def test_when_no_device_builds_the_first_choice_error_stops_the_command(pocl_builds_fail,
                                                                        monkeypatch):
    pocl, _ = pocl_builds_fail
    real = device_module.base_build_options
    monkeypatch.setattr(device_module, "base_build_options", lambda d: real(d) + (BREAK_FLAG,))
    with pytest.raises(UserError, match=f"^kernel build of brute.cl failed on {pocl.name}"):
        open_devices(None, ("brute.cl",))


def write_fake_icds(folder: Path, files: dict[str, str]) -> Path:
    folder.mkdir()
    for name, text in files.items():
        (folder / name).write_text(text)
    return folder


def test_the_icd_folder_keeps_every_runtime_but_intels_cpu_one(tmp_path):
    """Intel's GPU runtime (intel.icd) and other vendors' files are kept; the system's file for
    Intel's CPU runtime (libintelocl.so) gives way to the pip-installed one."""
    lib = tmp_path / "venv" / "lib" / "libintelocl.so"
    system = write_fake_icds(tmp_path / "system", {
        "intel.icd": "/usr/lib/x86_64-linux-gnu/intel-opencl/libigdrcl.so\n",
        "intel64.icd": "/opt/intel/oneapi/lib/intel64/libintelocl.so\n",
        "nvidia.icd": "libnvidia-opencl.so.1\n", "notes.txt": "not an ICD file\n"})
    vendors = tmp_path / "vendors"
    write_icd_folder(vendors, lib, system)
    assert {p.name: p.read_text() for p in vendors.iterdir()} == {
        "intel.icd": "/usr/lib/x86_64-linux-gnu/intel-opencl/libigdrcl.so\n",
        "nvidia.icd": "libnvidia-opencl.so.1\n", "intel-cpu.icd": f"{lib}\n"}
    other = write_fake_icds(tmp_path / "other", {
        "intel-cpu.icd": "/opt/intel/lib/libintelocl_emu.so\n",     # the FPGA emulator: kept
        "intel64.icd": "libintelocl.so.2024\n"})
    write_icd_folder(vendors, lib, other)
    assert {p.name: p.read_text() for p in vendors.iterdir()} == {
        "intel-cpu.icd": "/opt/intel/lib/libintelocl_emu.so\n", "pip-intel-cpu.icd": f"{lib}\n"}


def test_the_icd_folder_is_written_atomically_and_only_where_it_differs(tmp_path, monkeypatch):
    """Every file is written whole through a rename (replace_file); a second process finds the
    folder right and writes nothing, so a loader reading it meanwhile sees the same files; a
    file left wrong (a half-written one) is rewritten."""
    lib = tmp_path / "libintelocl.so"
    system = write_fake_icds(tmp_path / "system", {"intel.icd": "libigdrcl.so\n",
                                                   "pocl.icd": "libpocl.so.2\n"})
    vendors = tmp_path / "vendors"
    written = []
    real = device_module.replace_file
    monkeypatch.setattr(device_module, "replace_file", lambda p, t: written.append(p.name)
                        or real(p, t))
    write_icd_folder(vendors, lib, system)
    assert sorted(written) == ["intel-cpu.icd", "intel.icd", "pocl.icd"]
    before = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in vendors.iterdir()}
    written.clear()
    write_icd_folder(vendors, lib, system)
    assert written == []
    assert {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in vendors.iterdir()} == before
    (vendors / "pocl.icd").write_text("libpo")
    write_icd_folder(vendors, lib, system)
    assert written == ["pocl.icd"] and (vendors / "pocl.icd").read_text() == "libpocl.so.2\n"
    assert sorted(p.name for p in vendors.iterdir()) == ["intel-cpu.icd", "intel.icd", "pocl.icd"]


def test_register_pip_runtimes_points_the_loader_at_the_folder(tmp_path, monkeypatch):
    """With the system folder moved (SYSTEM_ICD_DIR) and no OCL_ICD_VENDORS of the user's, the
    loader is pointed at a folder holding the system's Intel GPU file and pip's Intel CPU one."""
    lib = Path(sys.prefix) / "lib" / "libintelocl.so"
    if not lib.is_file():
        pytest.skip(f"Intel's CPU runtime is not installed by pip here ({lib})")
    system = write_fake_icds(tmp_path / "system", {"intel.icd": "libigdrcl.so\n"})
    monkeypatch.setattr(device_module, "SYSTEM_ICD_DIR", system)
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    monkeypatch.delenv("OCL_ICD_VENDORS")
    device_module.register_pip_runtimes()
    vendors = Path(os.environ["OCL_ICD_VENDORS"])
    assert vendors.parent == tmp_path
    assert {p.name: p.read_text() for p in vendors.iterdir()} == {
        "intel.icd": "libigdrcl.so\n", "intel-cpu.icd": f"{lib}\n"}
