"""Fuzzing of the inputs: malformed scene and mesh files and absurd parameters. Whatever the
input, `wspd-cl render` either renders (exit 0, the image written) or refuses with one line on
stderr, exit 2, no traceback and nothing written; the scene loader raises only UserError."""
import random
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import SCENES, exit_code
from wspd_cl.errors import UserError
from wspd_cl.scene import load_scene

CORNELL_TOML = (SCENES / "cornell_box.toml").read_text().replace(
    '"cornell_box/', f'"{SCENES.as_posix()}/cornell_box/')
MESHES = [SCENES / "cornell_box" / "cornell_box.obj", SCENES / "sphere_hall" / "lights_warm.ply",
          SCENES / "stress" / "meshes" / "slat_comb.obj"]
TOKENS = ["nan", "inf", "-1", "0", "1e400", "-1e30", "1e30", '"x"', "[]", "[1, 2]", "{}",
          "true", "[[mesh]]", "[camera]", "=", "\n", "[", "]", '"', "#", "file = 3", "\x00", "é"]
FUZZ = settings(max_examples=30, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


def _render_or_refuse(tmp_path, capsys, scene_path, *extra):
    out = tmp_path / "out.png"
    out.unlink(missing_ok=True)
    code = exit_code(["render", str(scene_path), "-o", str(out), "--resolution", "4x4",
                       "--vpls", "8", "-q", *extra])
    err = capsys.readouterr().err
    assert code in (0, 2), err
    errors = [ln for ln in err.splitlines() if not ln.startswith("wspd-cl: warning:")]
    if code == 2:
        assert len(errors) == 1 and re.match(r"wspd-cl( render)?: error: ", errors[0]), err
        assert "Traceback" not in err and not out.exists()
    else:
        assert not errors and out.is_file()
    return code


def _mutate(text: str, rnd: random.Random, edits: int) -> str:
    for _ in range(edits):
        i = rnd.randrange(len(text) + 1)
        kind = rnd.randrange(4)
        if kind == 0:                                   # delete a slice
            text = text[:i] + text[i + rnd.randrange(1, 40):]
        elif kind == 1:                                 # insert a token
            text = text[:i] + rnd.choice(TOKENS) + text[i:]
        elif kind == 2:                                 # replace a value after an '='
            lines = text.splitlines()
            k = rnd.randrange(len(lines)) if lines else 0
            if lines and "=" in lines[k]:
                lines[k] = lines[k].split("=")[0] + "= " + rnd.choice(TOKENS)
            text = "\n".join(lines)
        else:                                           # duplicate a line
            lines = text.splitlines() or [""]
            k = rnd.randrange(len(lines))
            text = "\n".join(lines[:k + 1] + lines[k:])
    return text


@FUZZ
@given(seed=st.integers(0, 2**32 - 1), edits=st.integers(1, 4))
def test_mutated_scene_files_render_or_refuse(tmp_path, capsys, seed, edits):
    path = tmp_path / "scene.toml"
    path.write_text(_mutate(CORNELL_TOML, random.Random(seed), edits), encoding="utf-8")
    _render_or_refuse(tmp_path, capsys, path)


@FUZZ
@given(data=st.binary(max_size=300))
def test_random_bytes_as_a_scene_file_are_refused(tmp_path, capsys, data):
    path = tmp_path / "scene.toml"
    path.write_bytes(data)
    _render_or_refuse(tmp_path, capsys, path)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(mesh=st.sampled_from(MESHES), seed=st.integers(0, 2**32 - 1), cut=st.floats(0, 1),
       flips=st.integers(0, 20), suffix=st.sampled_from([None, ".obj", ".ply", ".glb", ".stl", ".off"]))
def test_damaged_mesh_files_load_or_raise_user_error(tmp_path, mesh, seed, cut, flips, suffix):
    """Truncated files and files with flipped bytes (under their own or another suffix)."""
    data = bytearray(mesh.read_bytes())
    data = data[:max(1, int(len(data) * cut))] if cut < 1 else data
    rng = np.random.default_rng(seed)
    for i in rng.integers(0, len(data), flips):
        data[i] = int(rng.integers(0, 256))
    path = tmp_path / f"damaged{suffix or mesh.suffix}"
    path.write_bytes(bytes(data))
    try:
        scene = load_scene(path)
    except UserError as exc:
        assert str(exc) and "\n" not in str(exc)
        return
    assert len(scene.triangles) > 0 and np.isfinite(scene.triangles).all()
    assert (scene.albedo >= 0).all() and (scene.albedo <= 1).all() and (scene.emission >= 0).all()


OPTIONS = {  # option -> the method it needs
    "--vpls": None, "--max-bounces": None, "--seed": None, "--clamp": None, "--exposure": None,
    "--eps": "wspd", "--error": "lightcuts", "--max-cut": "lightcuts", "--resolution": None}
ABSURD = ["nan", "inf", "-inf", "-1", "0", "1e30", "-1e30", "1e400", "abc", "", "1x1", "0x5",
          "3.5", "9" * 30]


@pytest.mark.parametrize("option", sorted(OPTIONS))
@pytest.mark.parametrize("value", ABSURD)
def test_absurd_parameters_render_or_refuse(tmp_path, capsys, option, value):
    method = OPTIONS[option]
    extra = ["--method", method] if method else []
    # the helper's own --resolution / --vpls come first, so the fuzzed value wins
    _render_or_refuse(tmp_path, capsys, SCENES / "cornell_box.toml", *extra, option, value)
