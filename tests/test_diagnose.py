"""black_image_causes (wspd_cl.scene.diagnose): the stress scenes that render black name their cause,
every scene that renders an image names none, and each cause is found in a scene built for it
(and not in its near twin that is lit)."""
import warnings

import numpy as np
import pytest

from conftest import SCENES
from scenes_util import box, make_scene, quad
from wspd_cl.scene.diagnose import black_image_causes
from wspd_cl.scene.loader import Camera, load_scene

STRESS = SCENES / "stress"
# the cases tests/test_stress.py renders black, and what must be named
BLACK = {"camera_inside": "the camera at (0, 0.8, 0) is inside a closed mesh that holds no emitter "
                          "(12 triangles within (-0.3, 0.5, -0.3) .. (0.3, 1.1, 0.3))",
         "sealed_light": "every emitter is sealed inside a closed mesh that the camera is outside "
                         "of (12 triangles within (-0.3, 0.5, -0.3) .. (0.3, 1.1, 0.3))",
         "light_facing_void": "every emitter (2 triangles) faces away from the scene"}
LIT = sorted({p.stem for p in STRESS.glob("*.toml")} - set(BLACK) - {"million_triangles",
                                                                     "million_vpls"})


def load(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")        # degenerate_triangles warns of what it drops
        return load_scene(path)


@pytest.mark.parametrize("case", sorted(BLACK))
def test_black_stress_scenes_name_their_cause(case):
    causes = black_image_causes(load(STRESS / f"{case}.toml"))
    assert len(causes) == 1 and causes[0].startswith(BLACK[case]), causes


@pytest.mark.parametrize("path", [SCENES / f"{name}.toml" for name in ("cornell_box", "lamp_city")]
                         + [STRESS / f"{name}.toml" for name in LIT], ids=lambda p: p.stem)
def test_lit_scenes_name_no_cause(path):
    assert black_image_causes(load(path)) == []


ROOM = box([-1, 0, -1], [1, 2, 1], inward=True)
GREY, OFF = (0.6, 0.6, 0.6), (0, 0, 0)
CAMERA = Camera((0, 1, -0.9), (0, 1, 0))


def lamp(c=(0, 1.9, 0), flip=False, size=0.2):
    """A light quad at c facing down (flip: facing up)."""
    return quad(c, [size, 0, 0], [0, 0, size], flip=flip), (0.5, 0.5, 0.5), (5, 5, 5)


def test_a_camera_looking_away_from_everything():
    lit = make_scene([(ROOM, GREY, OFF), lamp()], CAMERA)
    assert black_image_causes(lit) == []
    away = make_scene([(ROOM[:2], GREY, OFF), lamp()], Camera((0, 1, -2), (0, 1, -3)))
    assert black_image_causes(away) == [
        "the camera at (0, 1, -2) looks away from the scene: no triangle lies in front of it "
        "(look_at (0, 1, -3))"]


def test_emitters_in_the_plane_of_a_flat_scene_face_nothing():
    floor = quad([0, 0, 0], [1, 0, 0], [0, 0, 1], flip=True)
    light = quad([3, 0, 0], [0.2, 0, 0], [0, 0, 0.2])
    flat = make_scene([(floor, GREY, OFF), (light, GREY, (5, 5, 5))], Camera((0, 2, -2), (0, 0, 0)))
    assert black_image_causes(flat) == [
        "no emitter faces any geometry: the 2 emitter triangles have nothing on either side "
        "(the scene is flat)"]


def test_a_reversed_light_under_an_open_ceiling_faces_away():
    """Floor and walls without a ceiling, the light where the ceiling would be: facing up it
    shines into nothing; facing down it lights the room (and 1e-3 lower, facing up, the tops of
    the walls)."""
    open_room = ROOM[np.nonzero(~(ROOM[:, :, 1] == 2).all(axis=1))[0]]
    assert len(open_room) == 10
    for light in (lamp((0, 2, 0)), lamp((0, 1.999, 0), flip=True)):
        assert black_image_causes(make_scene([(open_room, GREY, OFF), light], CAMERA)) == []
    up = make_scene([(open_room, GREY, OFF), lamp((0, 2, 0), flip=True)], CAMERA)
    causes = black_image_causes(up)
    assert causes == ["every emitter (2 triangles) faces away from the scene: nothing lies on "
                      "the side it emits to, that of (v1 - v0) x (v2 - v0), while geometry lies "
                      "behind it (reversed winding?)"]


@pytest.mark.parametrize("inward", [False, True])
def test_an_emissive_closed_box_lights_the_side_it_faces(inward):
    """A closed box whose own faces emit: outward it lights the room the camera is in, inward
    it lights only its own inside."""
    glowing = (box([-0.2, 0.8, -0.2], [0.2, 1.2, 0.2], inward=inward), GREY, (3, 3, 3))
    causes = black_image_causes(make_scene([(ROOM, GREY, OFF), glowing], CAMERA))
    if inward:
        assert causes == ["every emitter is sealed inside a closed mesh that the camera is outside "
                          "of (12 triangles within (-0.2, 0.8, -0.2) .. (0.2, 1.2, 0.2))"]
    else:
        assert causes == []


def test_a_camera_in_the_same_closed_box_as_the_light_sees_it():
    """Nested closed meshes: the light and the camera both inside the inner box (lit), or the
    light inside it and the camera between the boxes (sealed)."""
    inner = (box([-0.5, 0.2, -0.5], [0.5, 1.8, 0.5], inward=True), GREY, OFF)
    light = lamp((0, 1.7, 0), size=0.1)
    inside = Camera((0, 1, -0.4), (0, 1, 0))
    assert black_image_causes(make_scene([(ROOM, GREY, OFF), inner, light], inside)) == []
    assert black_image_causes(make_scene([(ROOM, GREY, OFF), inner, light], CAMERA))[0].startswith(
        "every emitter is sealed inside a closed mesh that the camera is outside of (12 triangles "
        "within (-0.5, 0.2, -0.5) .. (0.5, 1.8, 0.5))")


def test_an_open_box_around_the_camera_separates_nothing():
    """A box missing one face is not closed: light gets in through the hole."""
    shell = box([-0.3, 0.5, -0.3], [0.3, 1.1, 0.3])[2:]
    camera = Camera((0, 0.8, 0), (0, 0.8, 1))
    open_box = make_scene([(ROOM, GREY, OFF), (shell, GREY, OFF), lamp()], camera)
    assert black_image_causes(open_box) == []
    whole = (box([-0.3, 0.5, -0.3], [0.3, 1.1, 0.3]), GREY, OFF)
    causes = black_image_causes(make_scene([(ROOM, GREY, OFF), whole, lamp()], camera))
    assert causes[0].startswith("the camera at (0, 0.8, 0) is inside a closed mesh")
