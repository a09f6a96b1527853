"""OpenCL devices: listing, selection by spec string, and programs built once per context.

Device specs (``--device`` or the WSPD_CL_DEVICE environment variable):
  ``P:D``      platform index P, device index D (as listed by ``wspd-cl devices``)
  ``TEXT``     the first device whose platform name, else device name, contains TEXT
               (case-insensitive), e.g. ``pocl``, ``intel``, ``nvidia``
  ``all``, ``A,B``  several devices (render only): every device, or a comma list of specs
The default is the first usable PoCL CPU device, else the first usable device of any
platform; a device is usable when a program of the kernels' headers builds and runs on it
(wspd_cl.device.probe), and, for the devices a command opens (open_devices), when the command's
kernels build there.
"""
from __future__ import annotations

import functools
import hashlib
import os
import re
import warnings
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

import pyopencl as cl

from ..base.errors import UserError
from .kernel_constants import build_defines
from .atomic_files import replace_file
from .probe import ProbeProgram, Usability, build_error_line, usability
from .variants import VARIANT_FLAGS, BuildVariant

SYSTEM_ICD_DIR = Path("/etc/OpenCL/vendors")    # the system ICD loader's files, one per runtime
PIP_ICD = "intel-cpu.icd"        # the file naming pip's Intel CPU runtime in our vendors folder
INTEL_CPU_LIBRARY = re.compile(r"libintelocl\.so(\.\d+)*")   # Intel's CPU runtime (not its _emu)


def register_pip_runtimes() -> None:
    """Make OpenCL runtimes installed by pip visible to pyopencl's ICD loader (which finds PoCL
    beside itself): Intel's CPU runtime (a dependency on x86-64 Linux) ships an .icd naming a
    path that does not exist, so a vendors folder naming the installed libintelocl.so is written
    (write_icd_folder, with the ICD files of SYSTEM_ICD_DIR) and OCL_ICD_VENDORS set to it. Must
    run before the loader's first query (importing pyopencl makes none: list_devices calls this
    first); a user's own OCL_ICD_VENDORS is left alone."""
    if os.environ.get("OCL_ICD_VENDORS"):
        return
    import sys
    libs = [Path(p) / "lib" / "libintelocl.so" for p in dict.fromkeys((sys.prefix, sys.base_prefix))]
    found = [lib for lib in libs if lib.is_file()]
    if not found:
        return
    import tempfile
    key = hashlib.sha1(str(found[0]).encode()).hexdigest()[:12]
    vendors = Path(tempfile.gettempdir()) / f"wspd-cl-icd-{os.getuid()}-{key}"
    write_icd_folder(vendors, found[0], SYSTEM_ICD_DIR)
    os.environ["OCL_ICD_VENDORS"] = str(vendors)


def write_icd_folder(vendors: Path, library: Path, system: Path) -> None:
    """Make the folder vendors hold an ICD file naming library (pip's Intel CPU runtime, as
    PIP_ICD) and a copy of every ICD file of the folder system, but those that name Intel's CPU
    runtime (libintelocl.so, which library replaces): every other runtime's, Intel's GPU runtime
    (intel.icd, libigdrcl.so) included, is kept. Processes that start together (pytest's
    workers) share the folder, so a file is written only where its content differs, each
    atomically (replace_file), and files no longer wanted are removed: a reader never sees a
    part of one."""
    wanted = {}
    for icd in sorted(system.glob("*.icd")) if system.is_dir() else ():
        try:
            text = icd.read_text()
        except OSError:         # unreadable to us, and so to the loader
            continue
        if not INTEL_CPU_LIBRARY.fullmatch(Path(text.strip()).name):
            wanted[icd.name] = text
    ours = PIP_ICD
    while ours in wanted:       # a system file of that name naming another runtime keeps it
        ours = f"pip-{ours}"
    wanted[ours] = f"{library}\n"
    vendors.mkdir(exist_ok=True)
    for name, text in wanted.items():
        try:
            current = (vendors / name).read_text()
        except OSError:
            current = None
        if current != text:
            replace_file(vendors / name, text)
    for stale in vendors.glob("*.icd"):
        if stale.name not in wanted:
            stale.unlink(missing_ok=True)


KERNEL_DIR = Path(__file__).resolve().parents[1] / "kernels"     # installed: wspd_cl/kernels
if not KERNEL_DIR.is_dir():  # running from a source checkout: kernels/ beside the package
    KERNEL_DIR = Path(__file__).resolve().parents[2] / "kernels"
INCLUDE_DIR = KERNEL_DIR / "include"     # the headers the .cl files include
PYOPENCL_CL_DIR = Path(cl.__file__).resolve().parent / "cl"


@dataclass(frozen=True)
class DeviceInfo:
    spec: str
    platform: str
    name: str
    kind: str
    device: cl.Device
    failure: str = ""       # why the command's kernels did not build here (open_devices)

    @property
    def label(self) -> str:
        """The device as messages name it: spec, name and platform."""
        return f"{self.spec} {self.name} ({self.platform})"

    @property
    def is_pocl(self) -> bool:
        return POCL_PLATFORM in self.platform.lower()

    @property
    def usability(self) -> Usability:
        """Whether kernels build and run here: the probe's verdict (wspd_cl.device.probe, kept
        for the process and across processes), or not, with the failure's reason."""
        if self.failure:
            return Usability(False, self.failure)
        return usability(self.device, probe_program(self.device))


POCL_PLATFORM = "portable computing language"
OTHER_RUNTIMES = ("install a runtime that builds on this CPU: Debian's PoCL (apt-get install "
                  "pocl-opencl-icd) or Intel's CPU runtime (pip install intel-opencl-rt)")


class DeviceWarning(UserWarning):
    """A device was passed over because it cannot build or run kernels."""


_said: set[str] = set()     # the notes of the default's passing over said in this process


def list_devices() -> list[DeviceInfo]:
    """Every OpenCL device of every platform, with the ``P:D`` spec that selects it, usable or
    not (DeviceInfo.usability says)."""
    register_pip_runtimes()
    try:
        platforms = cl.get_platforms()
    except cl.Error:
        return []
    out = []
    for p, platform in enumerate(platforms):
        try:
            devices = platform.get_devices()
        except cl.Error:
            continue
        for d, device in enumerate(devices):
            kind = "/".join(name for name in ("CPU", "GPU", "ACCELERATOR")
                            if device.type & getattr(cl.device_type, name)) or "OTHER"
            out.append(DeviceInfo(f"{p}:{d}", platform.name.strip(), device.name.strip(), kind, device))
    return out


def preference_order(devices: list[DeviceInfo]) -> list[DeviceInfo]:
    """The order the default is looked for in: PoCL's CPU devices (PyPI's, bundled with
    pyopencl, before others such as Debian's), then every other device."""
    pocl = [i for i in devices if i.is_pocl and "CPU" in i.kind]
    if len(pocl) > 1 and (bundled := bundled_pocl_version()):
        pocl.sort(key=lambda i: pocl_version(i.device.platform.version) != bundled)
    return pocl + [i for i in devices if i not in pocl]


def pocl_version(platform_version: str) -> str | None:
    """The PoCL release in a platform version ("OpenCL 3.0 PoCL 3.0-rc2  Linux, ..." -> "3.0-rc2")."""
    m = re.search(r"PoCL (\S+)", platform_version)
    return m.group(1) if m else None


@functools.cache
def bundled_pocl_version() -> str | None:
    """The release of the PoCL library bundled with pyopencl's wheels (pyopencl/.libs), read from
    the version string it reports; None without one."""
    for lib in sorted((Path(cl.__file__).resolve().parent / ".libs").glob("libpocl*.so*")):
        m = re.search(rb"OpenCL \d+\.\d+ PoCL (\S+)", lib.read_bytes())
        if m:
            return m.group(1).decode("ascii", "replace")
    return None


def default_device(devices: list[DeviceInfo]) -> DeviceInfo | None:
    """The first usable PoCL CPU device, else the first usable device; None if none is (as
    select_device(None) chooses, without its warning)."""
    return next((i for i in preference_order(devices) if i.usability.usable), None)


def found_devices() -> list[DeviceInfo]:
    """list_devices(), or a UserError when there is none."""
    devices = list_devices()
    if not devices:
        raise UserError("no OpenCL device found (is pocl-binary-distribution installed?)")
    return devices


def usable_devices(devices: list[DeviceInfo], purpose: str,
                   allow_none: bool = False) -> list[DeviceInfo]:
    """The usable devices of devices, in their order, with a DeviceWarning naming the others
    (for purpose, e.g. "--device all"); a UserError when none is usable, unless allow_none."""
    usable = [i for i in devices if i.usability.usable]
    if not usable and devices and not allow_none:
        raise none_usable(devices)
    skipped = [i for i in devices if i not in usable]
    if skipped:
        warnings.warn(DeviceWarning(f"{purpose}: passed over {passed_over(skipped)}"), stacklevel=2)
    return usable


def passed_over(infos: list[DeviceInfo]) -> str:
    """Devices that cannot be used, each with its reason, on one line."""
    return "; ".join(f"{i.label}, which {i.usability.reason}" for i in infos)


def none_usable(devices: list[DeviceInfo]) -> UserError:
    """The error of a machine none of whose devices can run the kernels."""
    return UserError(f"no OpenCL device can run wspd-cl's kernels: {passed_over(devices)}; "
                     f"{OTHER_RUNTIMES}")


def note_passed_over(skipped: list[DeviceInfo], chosen: DeviceInfo, verbose: bool) -> None:
    """Say, in a DeviceWarning and once per process, that the default passed over the devices
    skipped (each with its reason) for chosen, where that tells the user something: with
    verbose, or where the default left the runtime a user expects (chosen is not a PoCL CPU
    device while a PoCL device was passed over). Otherwise `wspd-cl devices` says it."""
    left_pocl = any(i.is_pocl for i in skipped) and not (chosen.is_pocl and "CPU" in chosen.kind)
    note = f"passed over {passed_over(skipped)}; using {chosen.label}"
    if skipped and (verbose or left_pocl) and note not in _said:
        _said.add(note)
        warnings.warn(DeviceWarning(note), stacklevel=3)


def select_devices(spec: str | None = None, verbose: bool = False) -> list[DeviceInfo]:
    """Several devices: ``all`` (the usable ones, the others named in a DeviceWarning), or a
    comma list of specs; else the one of select_device (verbose: as there)."""
    if spec is None and os.environ.get("WSPD_CL_DEVICE"):
        spec = os.environ["WSPD_CL_DEVICE"]
    if spec is not None and spec.strip().lower() == "all":
        return usable_devices(found_devices(), "--device all")
    if spec is not None and "," in spec:
        chosen = [select_device(part.strip()) for part in spec.split(",")]
        if len({c.spec for c in chosen}) < len(chosen):
            raise UserError(f"--device {spec}: a device is named twice")
        return chosen
    return [select_device(spec, verbose)]


def select_device(spec: str | None = None, verbose: bool = False) -> DeviceInfo:
    """The device named by spec (or $WSPD_CL_DEVICE, or the default), which must be usable: a
    text spec takes the first usable device it matches. UserError if none matches or the one
    named cannot build or run kernels; the default's passing over an unusable device is said
    as note_passed_over says (verbose: always)."""
    source = "--device"
    if spec is None and os.environ.get("WSPD_CL_DEVICE"):
        spec, source = os.environ["WSPD_CL_DEVICE"], "WSPD_CL_DEVICE="
    devices = found_devices()
    if spec is None:
        order = preference_order(devices)
        chosen = next((i for i in order if i.usability.usable), None)
        if chosen is None:
            raise none_usable(devices)
        note_passed_over(order[:order.index(chosen)], chosen, verbose)
        return chosen
    where = f"WSPD_CL_DEVICE={spec}" if source != "--device" else f"--device {spec}"
    if not spec.strip():
        raise UserError(f"{source}: empty device spec (see `wspd-cl devices`)")
    matches = matching_devices(spec, devices)
    if not matches:
        known = ", ".join(f"{i.spec} ({i.name})" for i in devices)
        raise UserError(f"{where}: no such OpenCL device (available: {known})")
    chosen = next((i for i in matches if i.usability.usable), None)
    if chosen is None:
        raise UserError(f"{where}: {passed_over(matches[:1])}; name another device (see "
                        f"`wspd-cl devices`), or {OTHER_RUNTIMES}")
    return chosen


def matching_devices(spec: str, devices: list[DeviceInfo]) -> list[DeviceInfo]:
    """The devices a non-empty spec names, best first: ``P:D`` exactly; text in platform names
    first ("intel" is Intel's runtime, not PoCL's "pthread-Intel(R) ..." CPU), then in device
    names, each in preference_order."""
    if re.fullmatch(r"\d+:\d+", spec):
        return [i for i in devices if i.spec == spec]
    text = spec.lower()
    out = []
    for field in ("platform", "name"):
        for info in preference_order(devices):
            value = getattr(info, field).lower()
            if info not in out and (text in value or (text == "pocl" and POCL_PLATFORM in value)):
                out.append(info)
    return out


def _include_dirs() -> list[Path]:
    """The -I folders; some OpenCL compilers cannot take a path with spaces in a build option,
    so such a folder is reached through a symbolic link in a temporary folder (one per set of
    folders and process)."""
    return list(_reachable_dirs((INCLUDE_DIR, PYOPENCL_CL_DIR)))


@functools.cache
def _reachable_dirs(dirs: tuple[Path, ...]) -> tuple[Path, ...]:
    """dirs, or links to them in a temporary folder when one's path has a space."""
    if not any(" " in str(d) for d in dirs):
        return dirs
    import atexit
    import shutil
    import tempfile
    links = Path(tempfile.mkdtemp(prefix="wspd-cl-include-"))
    atexit.register(shutil.rmtree, links, ignore_errors=True)
    for i, d in enumerate(dirs):
        (links / str(i)).symlink_to(d, target_is_directory=True)
    return tuple(links / str(i) for i in range(len(dirs)))


def open_devices(spec: str | None, kernel_files: tuple[str, ...],
                 variant: BuildVariant | dict = BuildVariant(), verbose: bool = False
                 ) -> list[Device]:
    """The devices a command runs on, opened, with kernel_files (names in kernels/) built on each
    in variant (a BuildVariant, or its flags as a dict: Device.with_variant's twin; the Device
    returned is the plain one, its twin kept). spec as select_devices takes it (None: the
    default, or $WSPD_CL_DEVICE). The default passes over a device whose build fails as it
    passes over one the probe finds unusable (its reason "cannot build kernels: <the build
    log's first error line> (<file>)"; said as note_passed_over says, verbose: always) and
    takes the next usable one; ``all`` passes it over, named in a DeviceWarning. A device the
    user named, or the default's first choice when no device builds, stops the command with
    the build's one-line UserError."""
    flags = variant if isinstance(variant, dict) else asdict(variant)
    named = spec if spec is not None else os.environ.get("WSPD_CL_DEVICE") or None
    if named is not None and named.strip().lower() != "all":
        return [_built(Device.open(info), kernel_files, flags)
                for info in select_devices(spec, verbose)]
    candidates = select_devices("all") if named is not None else preference_order(found_devices())
    opened, skipped, first_error = [], [], None
    for info in candidates:
        if not info.usability.usable:
            skipped.append(info)
            continue
        try:
            opened.append(_built(Device.open(info), kernel_files, flags))
        except KernelBuildError as exc:
            skipped.append(replace(info, failure=exc.reason))
            first_error = first_error or exc
            continue
        if named is None:
            note_passed_over(skipped, info, verbose)
            return opened
    if not opened:
        raise first_error or none_usable(candidates)
    if skipped:
        warnings.warn(DeviceWarning(f"--device all: passed over {passed_over(skipped)}"),
                      stacklevel=2)
    return opened


def _built(device: Device, kernel_files: tuple[str, ...], flags: dict) -> Device:
    """device, once kernel_files are built in its twin of flags (KernelBuildError if one fails)."""
    twin = device.with_variant(**flags)
    for filename in kernel_files:
        twin.programs.program(filename)
    return device


def probe_program(device: cl.Device) -> ProbeProgram:
    """What the probe builds on device: every header of kernels/include/, with the options of
    every wspd-cl build there (base_build_options), once with no variant flag and once with
    every flag of device/variants.py."""
    base = base_build_options(device)
    every = BuildVariant(**{name: True for name in VARIANT_FLAGS}).options()
    headers = sorted(INCLUDE_DIR.glob("*.h"))
    return ProbeProgram(tuple(h.name for h in headers), (base, base + every),
                        headers_digest(headers))


def headers_digest(headers: list[Path]) -> str:
    """A SHA-256 hex digest of the names and contents of headers and of pyopencl's version (the
    headers ours include from its OpenCL folder, Random123's, change only with it)."""
    h = hashlib.sha256(cl.VERSION_TEXT.encode())
    for path in headers:
        h.update(b"\0" + path.name.encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


def platform_build_options(device: cl.Device) -> list[str]:
    """Build options a platform needs to run our kernels at all. Oclgrind (21.10, Debian's) cannot
    interpret the llvm.experimental.noalias.scope.decl calls that LLVM's inliner leaves behind
    (Random123's forced inlining at -O0, our own helpers at -O2): build at -O0 without forced
    inlining there, which also keeps its diagnostics close to the source."""
    if "oclgrind" in device.platform.name.lower():
        return ["-cl-opt-disable", "-DR123_FORCE_INLINE(decl)=decl"]
    return []


def base_build_options(device: cl.Device) -> tuple[str, ...]:
    """The options of every wspd-cl build on device (the probe's too): include folders, kernel
    argument names, the shared constants, the platform's own."""
    return tuple([f"-I{d}" for d in _include_dirs()] + ["-cl-kernel-arg-info"] + build_defines()
                 + platform_build_options(device))


KERNEL_SCALARS = {"int": np.int32, "uint": np.uint32, "float": np.float32}
KERNEL_VECTORS = {"float4": (np.float32, 4)}


@dataclass(frozen=True)
class KernelArg:
    """One parameter of a kernel's signature: name, type name (e.g. "float", "float4",
    "CutEntry"), and whether it is a pointer (a buffer)."""
    name: str
    type: str
    pointer: bool

    def value(self, v, where: str):
        """v as the kernel takes it: a buffer as it is, a scalar or vector as its numpy type."""
        if self.pointer:
            if isinstance(v, DeviceArray):
                return v.buffer
            if not isinstance(v, cl.MemoryObjectHolder):
                raise TypeError(f"{where}: argument '{self.name}' is a buffer, got {type(v).__name__}")
            return v
        if self.type in KERNEL_SCALARS:
            return KERNEL_SCALARS[self.type](v)
        if self.type in KERNEL_VECTORS:
            dtype, n = KERNEL_VECTORS[self.type]
            a = np.ascontiguousarray(v, dtype=dtype)
            if a.shape != (n,):
                raise TypeError(f"{where}: argument '{self.name}' is a {self.type}, got shape {a.shape}")
            return a
        raise TypeError(f"{where}: argument '{self.name}' has a type ({self.type}) the host cannot pass")


def kernel_signatures(source: str) -> dict[str, tuple[KernelArg, ...]]:
    """The parameters of every `__kernel void name(...)` in an OpenCL source, in order."""
    source = re.sub(r"/\*.*?\*/|//[^\n]*", " ", source, flags=re.S)
    out = {}
    for m in re.finditer(r"__kernel\s+void\s+(\w+)\s*\(([^)]*)\)", source):
        args = []
        for decl in m.group(2).split(","):
            words = re.findall(r"\w+|\*", decl)
            name, pointer = words[-1], "*" in words
            type_ = [w for w in words[:-1] if w not in ("__global", "global", "const", "__constant",
                                                        "constant", "*", "restrict", "unsigned")]
            args.append(KernelArg(name, ("u" if "unsigned" in words else "") + type_[-1], pointer))
        out[m.group(1)] = tuple(args)
    return out


CPU_WORK_GROUP = 4    # work-items per work-group on CPU devices (at most; see work_group_size)


def work_group_size(device: cl.Device, global_size: tuple[int, ...]) -> tuple[int, ...] | None:
    """The local size of a launch: on a CPU device the largest divisor of the (1-D) global size
    up to CPU_WORK_GROUP, so that the cores share work-items whose cost varies (a pixel's rays, a
    tile's pairs) in small pieces — PoCL's own choice puts them in a few large work-groups
    (measured: 2.8x slower shadow-ray loops on the sphere hall); elsewhere the runtime's choice."""
    if len(global_size) != 1 or not device.type & cl.device_type.CPU:
        return None
    n = int(global_size[0])
    return (next(k for k in range(min(CPU_WORK_GROUP, max(n, 1)), 0, -1) if n % k == 0),)


class NamedKernel:
    """A cl.Kernel whose arguments are bound by name: `kernel(queue, (n,), offset=0, g_pos=buf,
    ...)`. The names and types come from the kernel's signature in its .cl file, checked against
    the names the runtime reports (built with -cl-kernel-arg-info) when the program is built; a
    call must name every argument exactly once, and scalars are converted to the declared type
    (int -> int32, float -> float32, float4 -> 4 float32)."""

    def __init__(self, kernel: cl.Kernel, filename: str, args: tuple[KernelArg, ...]):
        self.kernel, self.where = kernel, f"{filename}:{kernel.function_name}"
        self.args = args
        try:
            reported = [kernel.get_arg_info(i, cl.kernel_arg_info.NAME) for i in range(kernel.num_args)]
        except (cl.Error, AttributeError):       # a runtime that keeps no argument names
            reported = None
        if kernel.num_args != len(args) or (reported is not None
                                            and reported != [a.name for a in args]):
            raise RuntimeError(f"{self.where}: the runtime reports the arguments "
                               f"{reported or kernel.num_args}, the source parses as "
                               f"{[a.name for a in args]}")

    @property
    def arg_names(self) -> tuple[str, ...]:
        return tuple(a.name for a in self.args)

    def __call__(self, queue: cl.CommandQueue, global_size: tuple[int, ...], **values) -> cl.Event:
        missing = [a.name for a in self.args if a.name not in values]
        unknown = [k for k in values if k not in self.arg_names]
        if missing or unknown:
            raise TypeError(f"{self.where}: missing arguments {missing}, unknown arguments {unknown}")
        return self.kernel(queue, global_size, work_group_size(queue.device, global_size),
                           *(a.value(values[a.name], self.where) for a in self.args))


class KernelBuildError(UserError):
    """A kernel file that did not build on a device: the message names both and the build log's
    first error lines; reason is what open_devices says of the device it passes over."""

    def __init__(self, message: str, filename: str, first_line: str):
        super().__init__(message)
        self.reason = f"cannot build kernels: {first_line} ({filename})"


class Programs:
    """The wspd-cl kernels of one context and build variant (options: its -D flags,
    device/variants.py): each .cl file is built once, its kernels kept.

    ``programs.kernel("brute.cl", "shade_brute")`` returns a cached NamedKernel."""

    def __init__(self, context: cl.Context, options: tuple[str, ...] = ()):
        self.context = context
        self.options = list(base_build_options(context.devices[0])) + list(options)
        self._programs: dict[str, cl.Program] = {}
        self._kernels: dict[tuple, NamedKernel] = {}
        self._made: dict[str, object] = {}

    def program(self, filename: str) -> cl.Program:
        """The built program of kernels/filename."""
        if filename not in self._programs:
            source = (KERNEL_DIR / filename).read_text()
            try:
                with warnings.catch_warnings():     # warnings in a build log are not errors
                    warnings.simplefilter("ignore", cl.CompilerWarning)
                    program = cl.Program(self.context, source).build(options=self.options)
            except cl.Error as exc:
                lines = [" ".join(ln.split()) for ln in str(exc).splitlines()
                         if "error" in ln.lower()][:3]
                dev = self.context.devices[0].name.strip()
                raise KernelBuildError(f"kernel build of {filename} failed on {dev}: "
                                       + " | ".join(lines or [build_error_line(exc)]),
                                       filename, build_error_line(exc)) from None
            for name, args in kernel_signatures(source).items():   # each checked at build time
                self._kernels[filename, name] = NamedKernel(getattr(program, name), filename, args)
            self._programs[filename] = program
        return self._programs[filename]

    def kernel(self, filename: str, name: str) -> NamedKernel:
        self.program(filename)
        return self._kernels[filename, name]

    def made(self, key: str, make):
        """An object built once per context by make(context), kept under key: pyopencl's own
        generated kernels (scans, sorts), which it builds on first call."""
        if key not in self._made:
            with warnings.catch_warnings():     # warnings in a build log are not errors
                warnings.simplefilter("ignore", cl.CompilerWarning)
                self._made[key] = make(self.context)
        return self._made[key]


class Device:
    """A context with one profiling queue on its (first) device, and its Programs, built as
    variant says (device/variants.py; e.g. BuildVariant(skip_shadow_rays=True))."""

    def __init__(self, context: cl.Context, variant: BuildVariant = BuildVariant()):
        self.context = context
        self.queue = cl.CommandQueue(context,
                                     properties=cl.command_queue_properties.PROFILING_ENABLE)
        self.variant = variant
        self.programs = Programs(context, variant.options())
        self._twins = {variant: self}

    @classmethod
    def open(cls, info: DeviceInfo) -> "Device":
        return cls(cl.Context([info.device]))

    def with_variant(self, **flags) -> "Device":
        """This device, or its twin on the same context and queue whose programs are built with
        the variant's flags changed as given (e.g. cutouts=True), made once and kept: the twins
        of a device share their buffers, and each builds its own kernels."""
        variant = replace(self.variant, **flags)
        if variant not in self._twins:
            twin = object.__new__(Device)
            twin.context, twin.queue, twin.variant = self.context, self.queue, variant
            twin.programs = Programs(self.context, variant.options())
            twin._twins = self._twins
            self._twins[variant] = twin
        return self._twins[variant]

    def upload_for_variant(self, arrays: dict[str, np.ndarray], flags: dict[str, bool]
                           ) -> tuple["Device", dict[str, "DeviceArray"]]:
        """arrays uploaded (read-only, by name) with the twin of this device whose kernels read
        them: this device's variant with the given flags (device/variants.py) set as given
        (arrays that need a build, such as a scene with cut-outs, travel with it; no caller
        picks one)."""
        return self.with_variant(**flags), {k: self.upload(a) for k, a in arrays.items()}

    @property
    def name(self) -> str:
        d = self.context.devices[0]
        return f"{d.name.strip()} ({d.platform.name.strip()})"

    def upload(self, array: np.ndarray) -> "DeviceArray":
        """A read-only device copy of array, typed as it (an empty array gets a 16-byte buffer)."""
        flags = cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR
        array = np.ascontiguousarray(array)
        host = array if array.nbytes else np.zeros(4, dtype=np.float32)
        return DeviceArray(cl.Buffer(self.context, flags, hostbuf=host), array.dtype,
                           len(array) if array.ndim else 1, array.shape[1:])

    def array(self, dtype, rows: int, row: tuple[int, ...] = ()) -> "DeviceArray":
        """An uninitialised read-write device array of rows rows of dtype and shape row."""
        nbytes = array_bytes(dtype, rows, row)
        return DeviceArray(cl.Buffer(self.context, cl.mem_flags.READ_WRITE, size=max(nbytes, 16)),
                           np.dtype(dtype), int(rows), tuple(row))

    def read(self, array: "DeviceArray", start: int = 0, count: int | None = None) -> np.ndarray:
        """Rows [start, start + count) of a device array (default: to its end), as numpy."""
        count = array.rows - start if count is None else count
        if start < 0 or count < 0 or start + count > array.rows:
            raise ValueError(f"rows [{start}, {start + count}) of a device array of {array.rows}")
        out = np.empty((count, *array.row), dtype=array.dtype)
        if out.nbytes:
            cl.enqueue_copy(self.queue, out, array.buffer, src_offset=start * array.row_bytes)
        return out

    def check_fits(self, nbytes: int, largest: int, what: str) -> None:
        """Refuse, before allocating, work needing nbytes of device memory in all (largest in one
        buffer) when the device cannot hold it."""
        d = self.context.devices[0]
        if nbytes > d.global_mem_size or largest > d.max_mem_alloc_size:
            raise UserError(f"{what} needs {nbytes / 2**30:.2f} GiB of device memory (largest "
                            f"buffer {largest / 2**30:.2f} GiB); {d.name.strip()} has "
                            f"{d.global_mem_size / 2**30:.2f} GiB (largest buffer "
                            f"{d.max_mem_alloc_size / 2**30:.2f} GiB)")


@dataclass(frozen=True)
class DeviceArray:
    """A device buffer that knows what it holds: rows rows of dtype, each of shape row (e.g. a
    (n, 4) float32 array: rows n, row (4,)). Kernels take it where they take a buffer;
    Device.read reads it back as the array it is."""
    buffer: cl.Buffer
    dtype: np.dtype
    rows: int
    row: tuple[int, ...] = ()

    @property
    def row_bytes(self) -> int:
        return array_bytes(self.dtype, 1, self.row)


def array_bytes(dtype, rows: int, row: tuple[int, ...] = ()) -> int:
    """The bytes of rows rows of dtype, each of shape row."""
    return int(rows) * int(np.prod(row, dtype=np.int64)) * np.dtype(dtype).itemsize


RESOURCE_ERRORS = ("OUT_OF_RESOURCES", "OUT_OF_HOST_MEMORY", "MEM_OBJECT_ALLOCATION_FAILURE")


def opencl_error(where: str, exc: Exception) -> UserError:
    """A pyopencl error as one line naming the device(s) where it happened, with a hint when the
    device ran out of memory or resources."""
    text = " ".join(str(exc).split())
    hint = ("; the device ran out of memory or resources: try a smaller --resolution or fewer "
            "--vpls" if any(e in text for e in RESOURCE_ERRORS) else "")
    return UserError(f"OpenCL error on {where}: {text[:300]}{hint}")


def event_seconds(events) -> float:
    """Summed device execution time of profiled events, in seconds."""
    return sum((e.profile.end - e.profile.start) for e in events) * 1e-9
