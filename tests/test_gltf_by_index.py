"""A glTF primitive's material is the JSON entry its `material` index names, whatever other
materials share its name or factors, and COLOR_0 is read by its accessor's componentType (issue
50). Each primitive of the files written here is a unit quad of its own at x = 2k (k counting the
primitives of every mesh in order), so a triangle's x says which primitive it comes from."""

import json

import numpy as np
import pytest
import trimesh

from test_materials import caught
from test_mesh_loader import write_glb
from wspd_cl.base.errors import UserError
from wspd_cl.scene.loader import load_mesh_file, load_scene
from wspd_cl.scene.surface import GLASS

FLOAT, BYTE, UNSIGNED_BYTE, UNSIGNED_SHORT, UNSIGNED_INT = 5126, 5120, 5121, 5123, 5125
DTYPES = {FLOAT: np.float32, BYTE: np.int8, UNSIGNED_BYTE: np.uint8,
          UNSIGNED_SHORT: np.uint16, UNSIGNED_INT: np.uint32}
POINTS, LINES, LINE_LOOP, TRIANGLES, TRIANGLE_STRIP, TRIANGLE_FAN = 0, 1, 2, 4, 5, 6
QUAD = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float64)
FACTOR = [1.0, 0.5, 0.25]


def lamp(strength: float) -> dict:
    """An unnamed emissive material: FACTOR times strength (KHR_materials_emissive_strength)."""
    return {"emissiveFactor": FACTOR, "pbrMetallicRoughness": {"metallicFactor": 0.0},
            "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": strength}}}


def glass(ior: float) -> dict:
    """A smooth clear glass named "Glass" (KHR_materials_transmission 1) of the given ior."""
    return {"name": "Glass",
            "pbrMetallicRoughness": {"metallicFactor": 0.0, "roughnessFactor": 0.0},
            "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0},
                           "KHR_materials_ior": {"ior": ior}}}


def write(path, materials: list, meshes: list[list[dict]]):
    """A GLB file of the given materials and meshes, one node each: every primitive (a dict of
    optional `material`, `mode`, `indices` and `colour`: (rows, componentType, type) of its
    COLOR_0, integer types normalised) a unit quad at x = 2k."""
    blobs, views, accessors = [], [], []

    def accessor(values, kind, component, normalized=False) -> int:
        array = np.asarray(values, DTYPES[component])
        views.append({"buffer": 0, "byteOffset": sum(len(b) for b in blobs),
                      "byteLength": array.nbytes})
        blobs.append(array.tobytes() + b"\0" * (-array.nbytes % 4))
        acc = {"bufferView": len(views) - 1, "componentType": component, "count": len(array),
               "type": kind}
        if normalized:
            acc["normalized"] = True
        if kind == "VEC3" and component == FLOAT:
            acc["min"], acc["max"] = array.min(axis=0).tolist(), array.max(axis=0).tolist()
        accessors.append(acc)
        return len(accessors) - 1

    out, k = [], 0
    for mesh in meshes:
        prims = []
        for spec in mesh:
            prim = {"attributes": {"POSITION": accessor(QUAD + [2 * k, 0, 0], "VEC3", FLOAT)},
                    "indices": accessor(spec.get("indices", [0, 1, 2, 0, 2, 3]), "SCALAR",
                                        UNSIGNED_SHORT),
                    "mode": spec.get("mode", TRIANGLES)}
            if "material" in spec:
                prim["material"] = spec["material"]
            if "colour" in spec:
                rows, component, kind = spec["colour"]
                prim["attributes"]["COLOR_0"] = accessor([rows] * 4, kind, component,
                                                         component != FLOAT)
            prims.append(prim)
            k += 1
        out.append({"primitives": prims})
    doc = {"asset": {"version": "2.0"}, "scene": 0,
           "scenes": [{"nodes": list(range(len(meshes)))}],
           "nodes": [{"mesh": m} for m in range(len(meshes))], "meshes": out,
           "materials": materials, "accessors": accessors, "bufferViews": views,
           "buffers": [{"byteLength": sum(len(b) for b in blobs)}]}
    return write_glb(path, doc, b"".join(blobs))


def rewrite(path, patch):
    """The GLB file at path with its JSON changed by patch(doc), in place."""
    data = path.read_bytes()
    length = int.from_bytes(data[12:16], "little")
    doc = json.loads(data[20:20 + length])
    patch(doc)
    rest = data[20 + length:]
    buffer = rest[8:8 + int.from_bytes(rest[:4], "little")]
    return write_glb(path, doc, buffer)


def primitive_of(scene) -> np.ndarray:
    """(n,) int: the primitive (counted over the file, quads at x = 2k) of each triangle."""
    return np.floor(scene.triangles[:, :, 0].min(axis=1) / 2 + 0.25).astype(int)


def emission_by_primitive(scene) -> dict[int, np.ndarray]:
    k = primitive_of(scene)
    return {int(p): scene.emission[k == p] for p in np.unique(k)}


def test_unnamed_lamps_keep_their_own_emissive_strength(tmp_path):
    """Two unnamed materials of one emissiveFactor, strengths 50 and 10: each primitive emits
    its own material's factor x strength (the loader once matched materials by name and
    factors, found two and fell back to trimesh's, which knows no strength)."""
    path = write(tmp_path / "lamps.glb", [lamp(50), lamp(10)],
                 [[{"material": 0}, {"material": 1}, {"material": 0}]])
    emitted = emission_by_primitive(load_scene(path))
    assert sorted(emitted) == [0, 1, 2]
    for k, strength in enumerate([50, 10, 50]):
        np.testing.assert_allclose(emitted[k], np.tile(np.multiply(FACTOR, strength), (2, 1)))


def test_glass_materials_of_one_name_keep_their_own_ior(tmp_path):
    """Two materials named "Glass", of the same factors, differing only in KHR_materials_ior:
    both load as glass, each of its own ior."""
    path = write(tmp_path / "glass.glb", [glass(1.5), glass(1.33), lamp(1)],
                 [[{"material": 0}, {"material": 1}], [{"material": 2}]])
    scene = load_scene(path)
    k = primitive_of(scene)
    assert scene.surface is not None and sorted(np.unique(k)) == [0, 1, 2]
    for p, ior in ((0, 1.5), (1, 1.33)):
        assert (scene.surface.kind[k == p] == GLASS).all(), p
        np.testing.assert_allclose(scene.surface.ior[k == p], ior, rtol=1e-6)
    assert (scene.surface.kind[k == 2] != GLASS).all()


COLOUR = np.array([0.8, 0.4, 0.2, 1.0])
# name: (componentType, type, the code of 1)
COLOUR_CODINGS = {"FLOAT VEC3": (FLOAT, "VEC3", 1), "FLOAT VEC4": (FLOAT, "VEC4", 1),
                  "UNSIGNED_BYTE VEC4": (UNSIGNED_BYTE, "VEC4", 255),
                  "UNSIGNED_SHORT VEC4": (UNSIGNED_SHORT, "VEC4", 65535)}


def test_colour_0_of_every_component_type_gives_the_same_albedo(tmp_path):
    """COLOR_0 as FLOAT, normalised UNSIGNED_BYTE and normalised UNSIGNED_SHORT gives one albedo
    (within 1/255 of the colour: a primitive without a material keeps trimesh's 8-bit copy),
    with a white material and without one; with the material, the accessor's value exactly (the
    loader once divided every type by 255: a FLOAT colour 255 times too dark, an UNSIGNED_SHORT
    one refused as an albedo above 1)."""
    albedo, exact = {}, {}
    for with_material in (True, False):
        for coding, (component, kind, largest) in COLOUR_CODINGS.items():
            rows = COLOUR[:int(kind[-1])] * largest
            rows = rows if component == FLOAT else np.round(rows)
            painted = {"colour": (rows, component, kind)}
            if with_material:
                painted["material"] = 1
            path = write(tmp_path / f"{coding.replace(' ', '_')}_{with_material}.glb",
                         [lamp(1), {"pbrMetallicRoughness": {"metallicFactor": 0.0}}],
                         [[painted, {"material": 0}]])
            scene = load_scene(path)
            albedo[coding, with_material] = scene.albedo[primitive_of(scene) == 0]
            exact[coding] = np.tile(rows[:3] / largest, (2, 1))
    for (coding, with_material), rows in albedo.items():
        np.testing.assert_allclose(rows, np.tile(COLOUR[:3], (2, 1)), atol=1 / 255,
                                   err_msg=f"{coding}, material: {with_material}")
        if with_material:
            np.testing.assert_allclose(rows, exact[coding], rtol=1e-6, err_msg=coding)


@pytest.mark.parametrize("component, material, accessor, expected", [
    (BYTE, 1, None, "COLOR_0 of componentType 5120 "),
    (UNSIGNED_INT, 1, None, "COLOR_0 of componentType 5125 "),
    (BYTE, None, None, "COLOR_0 of componentType 5120 "),
    (FLOAT, 1, 99, "COLOR_0 names accessor 99, but the file has 5 accessors")],
    ids=["BYTE", "UNSIGNED_INT", "BYTE without a material", "no such accessor"])
def test_a_colour_0_glTF_does_not_allow_is_refused(tmp_path, component, material, accessor,
                                                   expected):
    """glTF 2.0 allows COLOR_0 of FLOAT, UNSIGNED_BYTE and UNSIGNED_SHORT only, with or without
    a material, and of an accessor the file has (trimesh reads the file without the colours):
    a one-line error naming the file and what is wrong."""
    painted = {"colour": ([100, 50, 25, 127], component, "VEC4")}
    if material is not None:
        painted["material"] = material
    path = write(tmp_path / "c.glb", [lamp(1), {}], [[painted, {"material": 0}]])
    if accessor is not None:
        path = rewrite(path, lambda doc: doc["meshes"][0]["primitives"][0]["attributes"]
                       .update(COLOR_0=accessor))
    with pytest.raises(UserError, match="c.glb: " + expected) as err:
        load_mesh_file(path)
    assert "\n" not in str(err.value)


def test_skipped_primitives_leave_the_others_their_materials(tmp_path):
    """trimesh reads no line loop or triangle fan (it skips them) and makes geometries of no
    faces of points and lines: the triangles of the primitives after them, in that mesh and the
    next, still get their own materials, and the fan is said."""
    path = write(tmp_path / "skips.glb", [lamp(50), lamp(10)],
                 [[{"material": 0}, {"material": 0, "mode": TRIANGLE_FAN},
                   {"material": 1, "mode": LINE_LOOP}, {"material": 0, "mode": LINES},
                   {"material": 1}, {"material": 1, "mode": POINTS},
                   {"material": 0, "mode": TRIANGLE_STRIP, "indices": [0, 1, 3, 2]}],
                  [{"material": 1}, {"material": 0}]])
    scene, said = caught(lambda: load_scene(path))
    emitted = emission_by_primitive(scene)
    assert sorted(emitted) == [0, 4, 6, 7, 8]
    for k, strength in {0: 50, 4: 10, 6: 50, 7: 10, 8: 50}.items():
        np.testing.assert_allclose(emitted[k], np.tile(np.multiply(FACTOR, strength), (2, 1)))
    assert any("triangle-fan primitives (not rendered)" in s for s in said), said


def test_a_trimesh_that_merges_primitives_is_refused(tmp_path, monkeypatch):
    """Where trimesh's geometries are not the file's primitives one for one (here, trimesh
    merging a mesh's primitives into one geometry of two materials), no material can be found by
    its index: a one-line error naming the file, not materials guessed."""
    path = write(tmp_path / "merged.glb", [lamp(50), lamp(10)],
                 [[{"material": 0}, {"material": 1}]])
    load_scene_as_is = trimesh.load_scene
    monkeypatch.setattr(trimesh, "load_scene",
                        lambda *a, **k: load_scene_as_is(*a, merge_primitives=True, **k))
    assert len(trimesh.load_scene(str(path), process=False).geometry) == 1
    with pytest.raises(UserError, match="merged.glb: cannot pair trimesh's geometries with the "
                                        r"file's primitives \(1 geometries for 2 primitives\)"
                       ) as err:
        load_mesh_file(path)
    assert "\n" not in str(err.value)
