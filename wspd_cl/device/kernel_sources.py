"""The kernel sources a build reads: a .cl file and every header it includes, followed through
the headers' own includes, looked up as the OpenCL compiler looks them up (a quoted name first
beside the file that includes it, then in the -I folders: kernels/include/, pyopencl's). Caches of rendered images key on their digest, so that a
change to any file a kernel includes makes the cached images stale."""
from __future__ import annotations

import hashlib
import re
from pathlib import Path

from .opencl import KERNEL_DIR, PYOPENCL_CL_DIR

INCLUDE = re.compile(r'^\s*#\s*include\s*([<"])([^>"]+)[>"]', re.MULTILINE)


def include_closure(filenames, kernel_dir: Path = KERNEL_DIR) -> list[Path]:
    """The files that building the .cl files filenames (in kernel_dir) reads: those files, then
    every header reached through #include, each once, in the order first reached. A header of
    ours (a file in kernel_dir) includes only what is there: anything else is a
    FileNotFoundError naming the two files; pyopencl's headers also name system headers inside
    `#ifdef __cplusplus`, which an OpenCL build never reads, and those are passed over."""
    include_dirs = (kernel_dir / "include", PYOPENCL_CL_DIR)
    todo = [kernel_dir / name for name in filenames]
    seen: list[Path] = []
    while todo:
        path = todo.pop(0)
        if path in seen:
            continue
        seen.append(path)
        for quote, name in INCLUDE.findall(path.read_text()):
            places = ((path.parent,) if quote == '"' else ()) + include_dirs
            found = next((d / name for d in places if (d / name).is_file()), None)
            if found is not None:
                todo.append(found)
            elif path.is_relative_to(kernel_dir):
                raise FileNotFoundError(f"{path.name} includes {name}, which is in none of "
                                        f"{', '.join(str(d) for d in places)}")
    return seen


def sources_digest(filenames, kernel_dir: Path = KERNEL_DIR) -> str:
    """A SHA-256 hex digest of the names and contents of include_closure(filenames)."""
    h = hashlib.sha256()
    for path in include_closure(filenames, kernel_dir):
        h.update(path.name.encode() + b"\0" + path.read_bytes())
    return h.hexdigest()
