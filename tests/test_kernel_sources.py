"""The kernel sources behind a cached image: the include closure of a build, and its digest,
which changes when any file the build reads changes and only then."""
import shutil

import pytest

from wspd_cl.device.kernel_sources import include_closure, sources_digest
from wspd_cl.device.opencl import KERNEL_DIR, PYOPENCL_CL_DIR
from wspd_cl.images.cache import REFERENCE_KERNELS


@pytest.fixture()
def kernels(tmp_path):
    """A copy of the kernel folder that a test may change."""
    copy = tmp_path / "kernels"
    shutil.copytree(KERNEL_DIR, copy, ignore=shutil.ignore_patterns("__pycache__", "*.py"))
    return copy


def test_every_kernel_file_resolves_its_includes():
    for cl_file in sorted(KERNEL_DIR.glob("*.cl")):
        closure = include_closure([cl_file.name])
        assert closure[0] == cl_file and len(set(closure)) == len(closure)
        assert all(p.is_file() for p in closure)


def test_the_references_closure_holds_what_primary_and_brute_include():
    names = {p.name for p in include_closure(REFERENCE_KERNELS)}
    # primary.cl -> surface.h -> bvh.h, rng.h -> philox; brute.cl -> shading.h -> bvh.h -> common.h
    assert {"primary.cl", "brute.cl", "surface.h", "rng.h", "bvh.h", "shading.h", "common.h",
            "philox.cl"} <= names
    assert "lightcuts.cl" not in names and "bounds.h" not in names


def test_touching_any_included_file_changes_the_digest(kernels):
    before = sources_digest(REFERENCE_KERNELS, kernels)
    closure = [p for p in include_closure(REFERENCE_KERNELS, kernels)
               if not p.is_relative_to(PYOPENCL_CL_DIR)]
    assert len(closure) >= 7
    for path in closure:
        text = path.read_text()
        path.write_text(text + "\n// touched\n")
        assert sources_digest(REFERENCE_KERNELS, kernels) != before, path.name
        path.write_text(text)
    assert sources_digest(REFERENCE_KERNELS, kernels) == before


def test_files_outside_the_closure_keep_the_digest(kernels):
    before = sources_digest(REFERENCE_KERNELS, kernels)
    for name in ("slc.cl", "include/bounds.h", "include/lit_tree.h"):
        (kernels / name).write_text((kernels / name).read_text() + "\n// touched\n")
    assert sources_digest(REFERENCE_KERNELS, kernels) == before


def test_a_missing_header_is_named(kernels):
    (kernels / "include" / "rng.h").unlink()
    with pytest.raises(FileNotFoundError, match="surface.h includes rng.h"):
        include_closure(REFERENCE_KERNELS, kernels)
