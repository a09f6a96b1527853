"""Mesh files read exactly as written: what a file's contents are, and the corrections that
trimesh (5.2.5) needs before or after it reads them.

trimesh reads every format; this module sees to it that what it reads is what the file says:

- `sniff_format` names the format of a file's contents from its first bytes, so that a file whose
  contents contradict its suffix is refused instead of being parsed as something it is not.
- `canonical_obj` rewrites an OBJ file before trimesh parses it: relative (negative) indices
  resolved against the vertices declared so far, as the OBJ specification says (trimesh counts
  them from the end of the file: its issue #2364), and every statement in the one spelling
  trimesh's parser finds (it skips indented or tab-separated lines and reads `mtllib` inside
  comments); references to missing elements are refused.
- `ply_face_colors` reads a PLY file's face colours from what trimesh parsed (trimesh drops them
  beside vertex colours, and leaves them per polygon when it splits polygons into triangles) and
  gives each triangle its polygon's colour.

With a trimesh that reads relative OBJ indices from the running counts (its PR #2556), keeps one
spelling of face corners apart from another, reads indented statements and gives faces with
texture coordinates but no material the default colour, `canonical_obj` could shrink to its
checks of the references; with one that expands PLY face colours to triangles and keeps them beside vertex colours,
`ply_face_colors` could (tests/test_mesh_loader.py compares the loader with the formats'
specifications, with or without them; its test_trimesh_alone_misreads_the_fixture skips, saying
so, once trimesh alone reads relative indices right).
"""
from __future__ import annotations

import re

import numpy as np

from ..base.errors import UserError

FORMAT_NAMES = {"obj": "an OBJ", "ply": "a PLY", "glb": "a binary glTF (GLB)",
                "gltf": "a glTF (JSON)", "stl": "an STL", "off": "an OFF"}
SUFFIX_FORMATS = {".obj": "obj", ".ply": "ply", ".glb": "glb", ".gltf": "gltf", ".stl": "stl",
                  ".off": "off"}
SNIFF_BYTES = 65536
HEADERS = {"glb": "it does not start with 'glTF'", "ply": "it does not start with a 'ply' line",
           "gltf": "it does not start with '{'",
           "stl": "neither text starting with 'solid' nor a binary STL of its length"}

# statements of the OBJ specification (Wavefront, version 3.0), the first word of its lines
OBJ_KEYWORDS = frozenset(
    "v vt vn vp cstype deg bmat step p l f fo curv curv2 surf parm trim hole scrv sp end con g s "
    "mg o bevel c_interp d_interp lod usemap maps usemtl mtllib shadow_obj trace_obj ctech stech "
    "bsp bzp cdc cdp res".split())
_OFF_HEADER = re.compile(rb"(ST)?C?N?4?n?OFF")


def _first_word(head: bytes) -> bytes:
    """The first word of a text file's first line that is neither blank nor a '#' comment."""
    for line in head.splitlines():
        words = line.split()
        if words and not words[0].startswith(b"#"):
            return words[0]
    return b""


def sniff_format(head: bytes, size: int) -> str | None:
    """The format of a mesh file's contents, a key of FORMAT_NAMES, or None if its first bytes
    match none: head is the file's first SNIFF_BYTES bytes (or all of it), size its length in
    bytes (a binary STL is an 80-byte header, a uint32 count n and 50 bytes per triangle)."""
    if head.startswith(b"glTF"):
        return "glb"
    if re.match(rb"ply\r?\n", head):
        return "ply"
    if len(head) >= 84 and size == 84 + 50 * int.from_bytes(head[80:84], "little") \
            and (size == 84 or b"\0" in head[84:]):
        return "stl"
    text = head.removeprefix(b"\xef\xbb\xbf").lstrip()
    if text.startswith(b"{"):
        return "gltf"
    if text.startswith(b"solid") and (b"facet" in text or b"endsolid" in text):
        return "stl"
    if b"\0" in head:
        return None
    word = _first_word(head)
    if _OFF_HEADER.fullmatch(word):
        return "off"
    if word.decode("ascii", "replace") in OBJ_KEYWORDS:
        return "obj"
    return None


def check_contents(head: bytes, size: int, suffix: str, source: str) -> str:
    """The format a mesh file's suffix names, once its contents are checked against it; raises
    UserError when they are another format's, or lack the header that the suffix's format needs
    (head and size as for sniff_format)."""
    expected = SUFFIX_FORMATS[suffix.lower()]
    found = sniff_format(head, size)
    if found is not None and found != expected:
        raise UserError(f"{source}: the contents are {FORMAT_NAMES[found]} file, not {suffix} "
                        f"(rename the file to its format's suffix)")
    if found is None and expected in HEADERS:
        raise UserError(f"{source}: not {FORMAT_NAMES[expected]} file ({HEADERS[expected]})")
    if found is None and b"\0" in head:
        raise UserError(f"{source}: not a {suffix} text file (binary data)")
    return expected


# --------------------------------------------------------------------------- OBJ

_LISTS = (("v", "vertex", "vertices"), ("vt", "texture coordinate", "texture coordinates"),
          ("vn", "normal", "normals"))


def _statements(text: str):
    """(line number, line, words) of each statement of OBJ text with LF line ends: lines ending in
    a backslash joined to the next, blank lines and comment lines left out; words leave out a
    comment at the end ('#' onwards), the line is kept whole."""
    start, pending = 0, ""
    for number, line in enumerate(text.split("\n"), 1):
        if line.endswith("\\"):
            start = start if pending else number
            pending += line[:-1] + " "
            continue
        if pending:
            line, pending = pending + line, ""
        else:
            start = number
        words = (line.split("#", 1)[0] if "#" in line else line).split()
        if words:
            yield start, line, words


def _face_corners(corners: list[str], counts: list[int], highest: list[int],
                  where: str) -> list[tuple[int, int, int]]:
    """The 1-based (v, vt, vn) indices of a face's corners (`v`, `v/vt`, `v//vn` or `v/vt/vn`;
    0 where a corner gives no vt or vn); every index checked: 0 refused, a negative one counted
    back from counts (the v, vt, vn declared so far), the highest of each list recorded in
    highest (checked against the file's totals at its end). where names the line in messages."""
    out = []
    for corner in corners:
        if corner.isascii() and corner.isdigit():     # the common `v`, absolute: one check
            index = int(corner)
            if index == 0:
                raise UserError(f"{where}: vertex index 0 in {corner!r} (OBJ indices start at 1)")
            if index > highest[0]:
                highest[0] = index
            out.append((index, 0, 0))
            continue
        parts = corner.split("/")
        if len(parts) > 3 or not parts[0]:
            raise UserError(f"{where}: malformed face corner {corner!r} (expected v, v/vt, "
                            f"v//vn or v/vt/vn)")
        indices = [0, 0, 0]
        for k, part in enumerate(parts):
            if not part:                              # v//vn (or a trailing slash)
                continue
            try:
                index = int(part)
            except ValueError:
                raise UserError(f"{where}: malformed face corner {corner!r} (not an integer)") \
                    from None
            if index <= 0:
                what = _LISTS[k][1]
                if index == 0:
                    raise UserError(f"{where}: {what} index 0 in {corner!r} (OBJ indices start "
                                    f"at 1)")
                if counts[k] + index < 0:
                    raise UserError(f"{where}: relative {what} index {index} in {corner!r} "
                                    f"reaches before the first {what} ({counts[k]} declared so "
                                    f"far)")
                index += counts[k] + 1
            if index > highest[k]:
                highest[k] = index
            indices[k] = index
        out.append(tuple(indices))
    return out


def canonical_obj(data: bytes, source: str) -> bytes:
    """An OBJ file's bytes rewritten so that trimesh 5.2.5 reads what they say: the same
    geometry, groups, objects and materials, the same `v` and `f` statements in the same order.

    - Negative (relative) indices of `v`, `vt` and `vn` are resolved against the number of each
      declared before the face (each list counted on its own). Every index is checked: 0, a
      relative index before the first element and an index past the file's last element are
      errors naming the line; so is a face of fewer than 3 corners.
    - Faces with texture coordinates or normals are written as triangles (a polygon as a fan
      from its first corner, as trimesh splits one without them; with them it splits
      otherwise), in one corner form throughout the file, which spares trimesh's parser
      its confusion of different forms with equal numbers of fields: `v` when no face gives
      texture coordinates or normals, else `v/vt`, `v//vn` or `v/vt/vn` as the file uses them,
      a corner without one referring to a placeholder appended at the end (`vt 0 0`, or the
      zero normal `vn 0 0 0`, which the loader reads as "flat": wspd_cl/scene/surface.py).
    - Every statement on one line, its keyword and first argument one space apart (`v`, `f`:
      all words), whatever the file's spacing; comment lines, comments at the end of `v`, `vt`,
      `vn` and `f` lines (not of others: names may hold '#') and blank lines dropped,
      continuation lines (a trailing backslash) joined, LF line ends.

    Bytes that are not UTF-8 pass through unchanged (surrogateescape), for trimesh to decode.
    Costs about 1.5 microseconds per line (CPython, this project's machine): 1M triangles, 2 s."""
    text = data.decode("utf-8", "surrogateescape").replace("\r\n", "\n").replace("\r", "\n")
    counts, highest, out, faces = [0, 0, 0], [0, 0, 0], [], []
    lists = {key: k for k, (key, _, _) in enumerate(_LISTS)}
    for number, line, words in _statements(text):
        key = words[0]
        if key in lists:
            counts[lists[key]] += 1
            out.append(" ".join(words[:4]) if key != "v" else " ".join(words))
        elif key == "f" or key == "fo":               # `fo`: the superseded spelling of `f`
            if len(words) < 4:
                raise UserError(f"{source}: line {number}: a face needs at least 3 corners, got "
                                f"{len(words) - 1}")
            faces.append(len(out))
            out.append(_face_corners(words[1:], counts, highest, f"{source}: line {number}"))
        else:                                         # usemtl, mtllib, o, g, s, ...: as written
            rest = line.strip()[len(key):].strip()
            out.append(f"{key} {rest}" if rest else key)
    for (_, one, many), top, count in zip(_LISTS, highest, counts):
        if top > count:
            raise UserError(f"{source}: a face refers to {one} {top}, but the file declares "
                            f"{count} {many}")
    used = [highest[1] > 0, highest[2] > 0]          # some face gives a vt, a vn
    if not any(used):                             # vertex indices only: trimesh fans polygons
        for i in faces:
            out[i] = "f " + " ".join(str(v) for v, _, _ in out[i])
        return ("\n".join(out) + "\n").encode("utf-8", "surrogateescape")
    missing = [any(not c[k] for i in faces for c in out[i]) for k in (1, 2)]
    placeholder = [counts[1] + 1, counts[2] + 1]
    form = {(True, False): "{0}/{1}", (False, True): "{0}//{2}",
            (True, True): "{0}/{1}/{2}"}[tuple(used)]
    for i in faces:                               # polygons as fans from their first corner
        c = [form.format(v, t or placeholder[0], n or placeholder[1]) for v, t, n in out[i]]
        out[i] = "\n".join(f"f {c[0]} {c[k]} {c[k + 1]}" for k in range(1, len(c) - 1))
    if used[0] and missing[0]:
        out.append("vt 0 0")
    if used[1] and missing[1]:
        out.append("vn 0 0 0")
    return ("\n".join(out) + "\n").encode("utf-8", "surrogateescape")


# --------------------------------------------------------------------------- PLY

def _polygons(raw_face) -> np.ndarray | list:
    """A PLY face element's vertex lists as trimesh parsed them (a dict of arrays for ASCII
    files, a structured array for binary ones): an (n, k) int array when every polygon has k
    corners, else a list of n int arrays."""
    if isinstance(raw_face, dict):
        lists = next(raw_face[k] for k in ("vertex_indices", "vertex_index") if k in raw_face)
    else:
        name = next(k for k in ("vertex_indices", "vertex_index") if k in raw_face.dtype.names)
        lists = raw_face[name]["f1"]
    return list(lists) if np.asarray(lists).dtype == object else np.asarray(lists, dtype=np.int64)


def ply_polygon_of_triangle(raw_face) -> tuple[np.ndarray, np.ndarray]:
    """(polygon (m,) int64, corners (m, 3) int64): for each of the m triangles that trimesh makes
    of a PLY file's polygons, in its order, the polygon it comes from and its vertex indices;
    raw_face is the face element's data as trimesh parsed it (metadata['_ply_raw']).

    trimesh (`trimesh.geometry.triangulate_quads`) puts the triangles first, then the quads
    split along the diagonal from corner 0 (corners 0 1 2 of every quad, then 2 3 0 of every
    quad), then each larger polygon, in the file's order, as a fan from its corner 0."""
    polygons = _polygons(raw_face)
    sizes = np.array([len(p) for p in polygons], dtype=np.int64)
    groups = {}                                       # corners -> (polygon ids, (n, k) lists)
    for k in np.unique(sizes):
        ids = np.nonzero(sizes == k)[0]
        rows = polygons[ids] if isinstance(polygons, np.ndarray) else np.array(
            [polygons[i] for i in ids], dtype=np.int64)
        groups[int(k)] = (ids, rows.reshape(len(ids), int(k)))
    none = (np.zeros(0, np.int64), np.zeros((0, 3), np.int64))
    tri_ids, tris = groups.pop(3, none)
    quad_ids, quads = groups.pop(4, (none[0], np.zeros((0, 4), np.int64)))
    fan_ids, fans = [], []
    for k, (ids, rows) in groups.items():             # fans of k - 2 triangles, ordered by polygon
        fan_ids.append(np.repeat(ids, k - 2))
        fans.append(np.stack([np.repeat(rows[:, :1], k - 2, axis=1), rows[:, 1:-1], rows[:, 2:]],
                             axis=2).reshape(-1, 3))
    fan_ids = np.concatenate(fan_ids) if fan_ids else none[0]
    order = np.argsort(fan_ids, kind="stable")
    fans = np.concatenate(fans)[order] if fans else none[1]
    polygon = np.concatenate([tri_ids, quad_ids, quad_ids, fan_ids[order]])
    corners = np.concatenate([tris, quads[:, [0, 1, 2]], quads[:, [2, 3, 0]], fans])
    return polygon.astype(np.int64), corners.astype(np.int64)


def _columns(data, names) -> np.ndarray:
    """(n, len(names)) float64 columns of a PLY element's data as trimesh parsed it."""
    return np.column_stack([np.asarray(data[name], dtype=np.float64) for name in names])


def ply_face_colors(geom, source: str) -> np.ndarray | None:
    """(m, 3) float64 in [0, 1]: the face colours of the PLY file that trimesh read into geom,
    per triangle of geom (integer colours / 255, float ones as they are); None when geom does not
    come from a PLY file with face colours.

    trimesh 5.2.5 drops face colours when a file also has vertex colours, and leaves them per
    polygon when a polygon has more than 3 corners: read from the parsed file here, and mapped
    to triangles with ply_polygon_of_triangle, checked against trimesh's triangles (a UserError
    if a trimesh triangulates otherwise)."""
    raw = getattr(geom, "metadata", {}).get("_ply_raw", {})
    face = raw.get("face", {}).get("data")
    fields = face.keys() if isinstance(face, dict) else getattr(face, "dtype", np.dtype(int)).names
    if not {"red", "green", "blue"} <= set(fields or ()):
        return None
    rgb = _columns(face, ("red", "green", "blue"))
    if np.issubdtype(np.asarray(face["red"]).dtype, np.integer):
        rgb /= 255.0
    try:
        polygon, corners = ply_polygon_of_triangle(face)
        expected = _columns(raw["vertex"]["data"], "xyz")[corners]
    except (KeyError, StopIteration, IndexError, ValueError):   # not the PLY data we know
        expected = None
    ours = np.asarray(geom.vertices, dtype=np.float64)[np.asarray(geom.faces)]
    if expected is None or not np.array_equal(ours, expected):
        raise UserError(f"{source}: cannot match the PLY's face colours to trimesh's triangles "
                        f"(give the colours per vertex, or triangles only)")
    return rgb[polygon]
