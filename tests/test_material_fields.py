"""Every field a file's material can hold is either used or named in the file's warning (issue
39): a walk over the properties of glTF 2.0's material, pbrMetallicRoughness, textureInfo,
texture, sampler and mesh-primitive schemas (and the primitive's attribute semantics), and over
the MTL statements (Wavefront's and the PBR extension's). For each, a file that sets it to a
value other than its default is loaded beside one that does not:

- *used*: the loaded scene differs (triangles, albedo, emission or any surface array);
- *said*: the scene's warning names it (the phrase given);
- *no effect*: nothing differs and nothing is said, for the reason given (a label, a field
  that matters only beside another one that is itself said or used).

A schema property without an entry fails the walk, so a field added to the lists below must be
decided on."""
import io
import json

import numpy as np
import PIL.Image
import pytest

from test_materials import caught, write_image, write_obj
from test_mesh_loader import oriented, write_glb
from wspd_cl.scene.loader import load_mesh_file

# glTF 2.0's schemas (specification/2.0/schema/*.schema.json): each object's properties
SCHEMA = {
    "material": ["name", "extensions", "extras", "pbrMetallicRoughness", "normalTexture",
                 "occlusionTexture", "emissiveTexture", "emissiveFactor", "alphaMode",
                 "alphaCutoff", "doubleSided"],
    "pbrMetallicRoughness": ["baseColorFactor", "baseColorTexture", "metallicFactor",
                             "roughnessFactor", "metallicRoughnessTexture", "extensions",
                             "extras"],
    "textureInfo": ["index", "texCoord", "extensions", "extras"],
    "normalTextureInfo": ["index", "texCoord", "scale", "extensions", "extras"],
    "occlusionTextureInfo": ["index", "texCoord", "strength", "extensions", "extras"],
    "texture": ["sampler", "source", "name", "extensions", "extras"],
    "sampler": ["magFilter", "minFilter", "wrapS", "wrapT", "name", "extensions", "extras"],
    "primitive": ["attributes", "indices", "material", "mode", "targets", "extensions",
                  "extras"],
    "attributes": ["POSITION", "NORMAL", "TANGENT", "TEXCOORD_0", "TEXCOORD_1", "COLOR_0",
                   "COLOR_1", "JOINTS_0", "WEIGHTS_0"],
}
# the MTL statements (Wavefront's MTL, with the PBR extension's), lower case
MTL_STATEMENTS = ["ka", "kd", "ks", "ke", "ns", "ni", "d", "tr", "tf", "illum", "sharpness",
                  "map_ka", "map_kd", "map_ks", "map_ns", "map_d", "map_bump", "bump", "disp",
                  "decal", "refl", "norm", "map_ke", "pr", "pm", "ps", "pc", "pcr", "aniso",
                  "anisor", "map_pr", "map_pm", "map_ps"]

USED = "used"


def said(phrase):
    return ("said", phrase)


def no_effect(reason):
    return ("none", reason)


# --------------------------------------------------------------------------- glTF

def png(pixels) -> bytes:
    out = io.BytesIO()
    PIL.Image.fromarray(np.asarray(pixels, np.uint8)).save(out, format="PNG")
    return out.getvalue()


def base_file():
    """(doc, buffer): a quad of two triangles with a textured, double-sided diffuse material,
    its sampler, a second image and texture, a clamping sampler and spare accessors (normals,
    tangents, a second uv set, colours, joints, weights, a morph target) for the probes."""
    blobs, views, accessors = [], [], []

    def blob(data: bytes) -> int:
        offset = sum(len(b) for b in blobs)
        blobs.append(data + b"\0" * (-len(data) % 4))
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(data)})
        return len(views) - 1

    def accessor(values, kind, component=5126) -> int:
        array = np.asarray(values, {5126: np.float32, 5123: np.uint16, 5125: np.uint32}[component])
        acc = {"bufferView": blob(array.tobytes()), "componentType": component,
               "count": len(array), "type": kind}
        if kind == "VEC3" and component == 5126:
            acc["min"], acc["max"] = array.min(axis=0).tolist(), array.max(axis=0).tolist()
        accessors.append(acc)
        return len(accessors) - 1

    quad = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]
    acc = {
        "indices": accessor([0, 1, 2, 0, 2, 3], "SCALAR", 5123),
        "other_indices": accessor([0, 1, 3, 1, 2, 3], "SCALAR", 5123),
        "POSITION": accessor(quad, "VEC3"),
        "other_positions": accessor([[0, 0, 0], [2, 0, 0], [2, 1, 0], [0, 1, 0]], "VEC3"),
        "NORMAL": accessor([[0.3, 0, 0.954], [0, 0.3, 0.954], [0, 0, 1], [0, 0, 1]], "VEC3"),
        "TANGENT": accessor([[1, 0, 0, 1]] * 4, "VEC4"),
        "TEXCOORD_0": accessor([[0, 0], [1, 0.25], [0.75, 1], [0.25, 0.5]], "VEC2"),
        "TEXCOORD_1": accessor([[0.5, 0.5]] * 4, "VEC2"),
        "COLOR_0": accessor([[1, 0.5, 0.25, 1]] * 4, "VEC4"),
        "COLOR_1": accessor([[0.1, 0.9, 0.1, 1]] * 4, "VEC4"),
        "JOINTS_0": accessor([[0, 0, 0, 0]] * 4, "VEC4", 5123),
        "WEIGHTS_0": accessor([[1, 0, 0, 0]] * 4, "VEC4"),
        "target": accessor([[0, 0, 0.5]] * 4, "VEC3"),
    }
    images = [{"bufferView": blob(png([[[200, 10, 10], [10, 200, 10]],
                                       [[10, 10, 200], [90, 90, 90]]])), "mimeType": "image/png"},
              {"bufferView": blob(png([[[0, 0, 0], [255, 255, 255]],
                                       [[255, 255, 255], [0, 0, 0]]])), "mimeType": "image/png"}]
    doc = {
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": acc["POSITION"],
                                                   "TEXCOORD_0": acc["TEXCOORD_0"]},
                                    "indices": acc["indices"], "material": 0, "mode": 4}]}],
        "materials": [{"pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1.0],
                                                "baseColorTexture": {"index": 0},
                                                "metallicFactor": 0.0, "roughnessFactor": 1.0},
                       "doubleSided": True}],
        "textures": [{"source": 0, "sampler": 0}, {"source": 1, "sampler": 0}],
        "samplers": [{"magFilter": 9729, "minFilter": 9729},
                     {"wrapS": 33071, "wrapT": 33071}],
        "images": images,
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": sum(len(b) for b in blobs)}],
    }
    doc["_accessors"] = acc           # the probes' handles, removed before writing
    return doc, b"".join(blobs)


def material(doc):
    return doc["materials"][0]


def pbr(doc):
    return material(doc)["pbrMetallicRoughness"]


def primitive(doc):
    return doc["meshes"][0]["primitives"][0]


def attribute(name, handle=None):
    def patch(doc):
        primitive(doc)["attributes"][name] = doc["_accessors"][handle or name]
    return patch


def setting(target, **values):
    def patch(doc):
        target(doc).update(values)
    return patch


def steps(*patches):
    def patch(doc):
        for p in patches:
            p(doc)
    return patch


def removed(target, key):
    def patch(doc):
        target(doc).pop(key)
    return patch


def ext(name="EXT_made_up"):
    return {name: {}}


MASK = setting(material, alphaMode="MASK")
GLOWING = setting(material, emissiveFactor=[1.0, 1.0, 1.0])     # a probe's own base
MAP = {"index": 0}

GLTF_PROBES = {
    "material.name": (setting(material, name="a label"), no_effect("a label")),
    "material.extensions": (setting(material, extensions=ext()), said("extension EXT_made_up")),
    "material.extras": (setting(material, extras={"k": 1}), no_effect("application data")),
    "material.pbrMetallicRoughness": (removed(material, "pbrMetallicRoughness"), USED),
    "material.normalTexture": (setting(material, normalTexture=MAP), said("normal map")),
    "material.occlusionTexture": (setting(material, occlusionTexture=MAP),
                                  said("occlusion map")),
    "material.emissiveTexture": (setting(material, emissiveTexture=MAP), USED, GLOWING),
    "material.emissiveFactor": (setting(material, emissiveFactor=[1.0, 0.5, 0.25]), USED),
    "material.alphaMode": (setting(material, alphaMode="BLEND"), said("alpha blending")),
    "material.alphaMode MASK": (MASK, USED),
    "material.alphaCutoff": (steps(MASK, setting(material, alphaCutoff=0.3)), USED),
    "material.alphaCutoff without MASK": (setting(material, alphaCutoff=0.3),
                                          no_effect("glTF 2.0: read in MASK mode only")),
    "material.doubleSided": (setting(material, doubleSided=False), USED),

    "pbrMetallicRoughness.baseColorFactor": (setting(pbr, baseColorFactor=[0.2, 0.4, 0.6, 1]),
                                             USED),
    "pbrMetallicRoughness.baseColorTexture": (removed(pbr, "baseColorTexture"), USED),
    "pbrMetallicRoughness.metallicFactor": (setting(pbr, metallicFactor=0.3),
                                            said("metallic lobe")),
    "pbrMetallicRoughness.metallicFactor mirror": (setting(pbr, metallicFactor=1.0,
                                                           roughnessFactor=0.0), USED),
    "pbrMetallicRoughness.roughnessFactor": (setting(pbr, roughnessFactor=0.2),
                                             said("glossy specular layer")),
    "pbrMetallicRoughness.metallicRoughnessTexture": (
        setting(pbr, metallicRoughnessTexture=MAP), said("metallic-roughness map")),
    "pbrMetallicRoughness.extensions": (setting(pbr, extensions=ext()),
                                        said("pbrMetallicRoughness extension EXT_made_up")),
    "pbrMetallicRoughness.extras": (setting(pbr, extras={"k": 1}),
                                    no_effect("application data")),

    "textureInfo.index": (setting(lambda d: pbr(d)["baseColorTexture"], index=1), USED),
    "textureInfo.texCoord": (steps(attribute("TEXCOORD_1"),
                                   setting(lambda d: pbr(d)["baseColorTexture"], texCoord=1)),
                             said("texture coordinate set 1")),
    "textureInfo.extensions": (setting(lambda d: pbr(d)["baseColorTexture"],
                                       extensions={"KHR_texture_transform": {"scale": [2, 2]}}),
                               USED),
    "textureInfo.extensions other": (setting(lambda d: pbr(d)["baseColorTexture"],
                                             extensions=ext()),
                                     said("baseColorTexture extension EXT_made_up")),
    "textureInfo.extras": (setting(lambda d: pbr(d)["baseColorTexture"], extras={"k": 1}),
                           no_effect("application data")),
    "normalTextureInfo.index": (setting(material, normalTexture=MAP), said("normal map")),
    "normalTextureInfo.texCoord": (setting(material, normalTexture={"index": 0, "texCoord": 1}),
                                   said("normal map")),
    "normalTextureInfo.scale": (setting(material, normalTexture={"index": 0, "scale": 0.5}),
                                said("normal map")),
    "normalTextureInfo.extensions": (setting(material, normalTexture={"index": 0,
                                                                      "extensions": ext()}),
                                     said("normal map")),
    "normalTextureInfo.extras": (setting(material, normalTexture={"index": 0, "extras": {}}),
                                 said("normal map")),
    "occlusionTextureInfo.index": (setting(material, occlusionTexture=MAP),
                                   said("occlusion map")),
    "occlusionTextureInfo.texCoord": (setting(material, occlusionTexture={"index": 0,
                                                                          "texCoord": 1}),
                                      said("occlusion map")),
    "occlusionTextureInfo.strength": (setting(material, occlusionTexture={"index": 0,
                                                                          "strength": 0.5}),
                                      said("occlusion map")),
    "occlusionTextureInfo.extensions": (setting(material, occlusionTexture={
        "index": 0, "extensions": ext()}), said("occlusion map")),
    "occlusionTextureInfo.extras": (setting(material, occlusionTexture={"index": 0,
                                                                        "extras": {}}),
                                    said("occlusion map")),

    "texture.sampler": (setting(lambda d: d["textures"][0], sampler=1), USED),
    "texture.source": (setting(lambda d: d["textures"][0], source=1), USED),
    "texture.name": (setting(lambda d: d["textures"][0], name="a label"), no_effect("a label")),
    "texture.extensions": (setting(lambda d: d["textures"][0], extensions=ext()),
                           said("texture extension EXT_made_up")),
    "texture.extras": (setting(lambda d: d["textures"][0], extras={"k": 1}),
                       no_effect("application data")),

    "sampler.magFilter": (setting(lambda d: d["samplers"][0], magFilter=9728),
                          said("magFilter nearest")),
    "sampler.minFilter": (setting(lambda d: d["samplers"][0], minFilter=9728),
                          said("minFilter nearest")),
    "sampler.minFilter mipmaps": (setting(lambda d: d["samplers"][0], minFilter=9987),
                                  no_effect("mipmaps filter a minified texture; a pixel's "
                                            "gather points average it instead")),
    "sampler.wrapS": (setting(lambda d: d["samplers"][0], wrapS=33648), USED),
    "sampler.wrapT": (setting(lambda d: d["samplers"][0], wrapT=33071), USED),
    "sampler.name": (setting(lambda d: d["samplers"][0], name="a label"), no_effect("a label")),
    "sampler.extensions": (setting(lambda d: d["samplers"][0], extensions=ext()),
                           said("sampler extension EXT_made_up")),
    "sampler.extras": (setting(lambda d: d["samplers"][0], extras={"k": 1}),
                       no_effect("application data")),

    "primitive.attributes": (attribute("POSITION", "other_positions"), USED),
    "primitive.indices": (lambda d: primitive(d).update(indices=d["_accessors"]["other_indices"]),
                          USED),
    "primitive.material": (removed(primitive, "material"), USED),
    "primitive.mode": (setting(primitive, mode=5), USED),          # a triangle strip
    "primitive.mode fan": (lambda d: d["meshes"][0]["primitives"].append(
        dict(primitive(d), mode=6)), said("triangle-fan primitives")),
    "primitive.targets": (steps(lambda d: primitive(d).update(
        targets=[{"POSITION": d["_accessors"]["target"]}]),
        lambda d: d["meshes"][0].update(weights=[0.5])), said("morph targets")),
    "primitive.targets unweighted": (lambda d: primitive(d).update(
        targets=[{"POSITION": d["_accessors"]["target"]}]),
        no_effect("weights 0: the base shape is the shape")),
    "primitive.extensions": (setting(primitive, extensions=ext()),
                             said("primitive extension EXT_made_up")),
    "primitive.extras": (setting(primitive, extras={"k": 1}), no_effect("application data")),

    "attributes.POSITION": (attribute("POSITION", "other_positions"), USED),
    "attributes.NORMAL": (attribute("NORMAL"), USED),
    "attributes.TANGENT": (attribute("TANGENT"),
                           no_effect("read by normal maps only, which are said")),
    "attributes.TEXCOORD_0": (attribute("TEXCOORD_0", "TEXCOORD_1"), USED),
    "attributes.TEXCOORD_1": (attribute("TEXCOORD_1"),
                              no_effect("read where a texCoord names it, which is said")),
    "attributes.COLOR_0": (attribute("COLOR_0"), USED),
    "attributes.COLOR_1": (attribute("COLOR_1"),
                           no_effect("glTF 2.0: only COLOR_0 multiplies the base colour")),
    "attributes.JOINTS_0": (attribute("JOINTS_0"), no_effect("read by skins, which are said")),
    "attributes.WEIGHTS_0": (attribute("WEIGHTS_0"), no_effect("read by skins, which are said")),
}


def write(tmp_path, name, patch=None):
    doc, buffer = base_file()
    if patch is not None:
        patch(doc)
    doc.pop("_accessors")
    return write_glb(tmp_path / name, doc, buffer)


def snapshot(parts) -> list:
    """Everything the renderer takes from the loaded parts, as comparable arrays."""
    out = []
    for p in parts:
        out += [p.triangles, p.albedo, p.emission]
        s = p.surface
        if s is not None:
            out += [getattr(s, name) for name in s.PER_TRIANGLE]
            out += [np.asarray([t.wrap]) for t in s.textures] + [t.texels for t in s.textures]
        out.append(np.asarray([s is None]))
    return out


def same(a: list, b: list) -> bool:
    return len(a) == len(b) and all(x.shape == y.shape and np.array_equal(x, y)
                                    for x, y in zip(a, b))


def check(base, probed, said_now, expect, field):
    if expect == USED:
        assert not same(base, probed), f"{field}: neither used nor said"
    elif expect[0] == "said":
        assert any(expect[1] in s for s in said_now), (field, said_now)
    else:
        assert same(base, probed) and not said_now, (field, expect[1], said_now)


def test_every_gltf_schema_property_is_decided():
    fields = {f.split(" ")[0] for f in GLTF_PROBES}
    want = {f"{obj}.{prop}" for obj, props in SCHEMA.items() for prop in props}
    assert want <= fields, sorted(want - fields)


@pytest.fixture(scope="module")
def gltf_base(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fields")
    parts, said_now = caught(lambda: load_mesh_file(write(folder, "base.glb")))
    assert said_now == []
    return snapshot(parts)


@pytest.mark.parametrize("field", list(GLTF_PROBES))
def test_a_gltf_field_is_used_or_said(tmp_path, gltf_base, field):
    patch, expect, *base_patch = GLTF_PROBES[field]
    base = gltf_base
    if base_patch:                        # the field matters beside another: that is the base
        base = snapshot(load_mesh_file(write(tmp_path, "base.glb", base_patch[0])))
        patch = steps(base_patch[0], patch)
    parts, said_now = caught(lambda: load_mesh_file(write(tmp_path, "probe.glb", patch)))
    check(base, snapshot(parts), said_now, expect, field)


def test_a_triangle_strip_is_read_as_the_specification_says(tmp_path):
    """glTF 2.0, mode 5: triangle i is (p_i, p_{i+1+i%2}, p_{i+2-i%2}) over the indices."""
    (part,) = load_mesh_file(write(tmp_path, "strip.glb", setting(primitive, mode=5)))
    quad = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    idx = [0, 1, 2, 0, 2, 3]
    want = [quad[[idx[i], idx[i + 1 + i % 2], idx[i + 2 - i % 2]]] for i in range(len(idx) - 2)]
    assert sorted(map(oriented, part.triangles)) == sorted(map(oriented, want))


def test_a_skin_is_said(tmp_path):
    def patch(doc):
        doc["nodes"][0]["skin"] = 0
        doc["skins"] = [{"joints": [0]}]
    _, said_now = caught(lambda: load_mesh_file(write(tmp_path, "skin.glb", patch)))
    assert any("skins" in s for s in said_now), said_now


# --------------------------------------------------------------------------- MTL

OBJ = ("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
       "usemtl m\nf 1/1 2/2 3/3 4/4\n")
BASE_MTL = "newmtl m\nKd 0.5 0.5 0.5\n"
TEXTURE = np.array([[[200, 10, 10], [10, 200, 10]], [[10, 10, 200], [90, 90, 90]]], np.uint8)

MTL_PROBES = {
    "ka": ("Ka 1 1 1", no_effect("ambient light: computed here, not a material's")),
    "kd": ("Kd 0.2 0.4 0.6", USED),
    "ks": ("Ks 0.5 0.5 0.5", said("specular lobe")),
    "ke": ("Ke 1 1 1", USED),
    "ns": ("Ns 50", no_effect("the exponent of Ks's lobe, said with it")),
    "ni": ("Ni 1.3", no_effect("read for glass (illum 4, 6, 7)")),
    "d": ("d 0.5", said("transparency")),
    "tr": ("Tr 0.5", said("transparency")),
    "tf": ("Tf 0.5 0.5 0.5", no_effect("glass's tint, read with illum 4, 6, 7")),
    "illum": ("illum 7", USED),
    "sharpness": ("sharpness 60", no_effect("of refl's reflection map, which is said")),
    "map_ka": ("map_Ka t.png", said("ambient map")),
    "map_kd": ("map_Kd t.png", USED),
    "map_ks": ("map_Ks t.png", said("specular map")),
    "map_ns": ("map_Ns t.png", said("glossiness map")),
    "map_d": ("map_d t.png", USED),
    "map_bump": ("map_Bump t.png", said("bump map")),
    "bump": ("bump t.png", said("bump map")),
    "disp": ("disp t.png", said("displacement map")),
    "decal": ("decal t.png", said("decal map")),
    "refl": ("refl -type sphere t.png", said("reflection map")),
    "norm": ("norm t.png", said("normal map")),
    "map_ke": ("map_Ke t.png", said("emission map")),
    "pr": ("Pr 0.3", said("roughness")),
    "pm": ("Pm 1", said("metallic")),
    "ps": ("Ps 0.2", said("sheen")),
    "pc": ("Pc 0.3", said("clearcoat")),
    "pcr": ("Pcr 0.1", said("clearcoat roughness")),
    "aniso": ("aniso 0.5", said("anisotropy")),
    "anisor": ("anisor 0.2", said("anisotropy rotation")),
    "map_pr": ("map_Pr t.png", said("roughness map")),
    "map_pm": ("map_Pm t.png", said("metallic map")),
    "map_ps": ("map_Ps t.png", said("sheen map")),
    "unknown": ("Qx 1 2", said("MTL statement qx")),
}


def load_obj(tmp_path, extra: str):
    write_image(tmp_path / "t.png", TEXTURE)
    write_obj(tmp_path, OBJ, BASE_MTL + extra + "\n", light=False)
    return caught(lambda: load_mesh_file(tmp_path / "m.obj"))


def test_every_mtl_statement_is_decided():
    assert set(MTL_STATEMENTS) <= set(MTL_PROBES), sorted(set(MTL_STATEMENTS) - set(MTL_PROBES))


@pytest.mark.parametrize("statement", list(MTL_PROBES))
def test_an_mtl_statement_is_used_or_said(tmp_path, statement):
    (tmp_path / "base").mkdir()
    (tmp_path / "probe").mkdir()
    base, base_said = load_obj(tmp_path / "base", "")
    assert base_said == []
    line, expect = MTL_PROBES[statement]
    parts, said_now = load_obj(tmp_path / "probe", line)
    check(snapshot(base), snapshot(parts), said_now, expect, statement)
