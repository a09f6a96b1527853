"""RenderSettings checks itself when made, owns its gather grid, and its options are declared
once for every subcommand; progress bars stay quiet off a terminal."""
import argparse
import io
import pickle
from dataclasses import replace

import numpy as np
import pytest

from wspd_cl.base.errors import UserError
from wspd_cl.base.progress import NON_TERMINAL_INTERVAL_S, progress_bar
from wspd_cl.base.settings import (MAX_SPP, SETTING_OPTIONS, InvalidSetting, RenderSettings,
                                   add_setting_options, sample_grid)
from wspd_cl.cli import build_parser

INVALID = [
    ({"vpl_count": 0}, "vpls must be positive, got 0"),
    ({"vpl_count": 2.5}, "vpls must be positive, got 2.5"),
    ({"max_bounces": -1}, "max_bounces must be >= 0, got -1"),
    ({"clamp": float("nan")}, "clamp must be a finite number >= 0, got nan"),
    ({"clamp": -0.1}, "clamp must be a finite number >= 0, got -0.1"),
    ({"seed": 2**32}, "seed must be in [0, 2^32), got 4294967296"),
    ({"resolution": (0, 4)}, "resolution must be positive, got 0x4"),
    ({"resolution": (9000, 9000)}, "resolution 9000x9000 is larger than 8192x8192 pixels"),
    ({"resolution": 7}, "resolution must be (width, height), got 7"),
    ({"spp": 0}, f"spp must be an integer from 1 to {MAX_SPP}, got 0"),
    ({"spp": True}, f"spp must be an integer from 1 to {MAX_SPP}, got True"),
]


@pytest.mark.parametrize("values, message", INVALID)
def test_an_invalid_render_settings_cannot_be_made(values, message):
    with pytest.raises(InvalidSetting) as err:
        RenderSettings(**values)
    assert str(err.value) == message
    with pytest.raises(InvalidSetting):          # nor made from a valid one
        replace(RenderSettings(), **values)


def test_made_names_the_source_and_the_setting_as_it_calls_it():
    with pytest.raises(UserError, match=r"^scene.toml: \[image\] spp must be an integer"):
        RenderSettings.made("scene.toml", {"spp": "[image] spp"}, spp=1000)
    with pytest.raises(UserError, match=r"^scene.toml: vpls must be positive, got -3$"):
        RenderSettings.made("scene.toml", vpl_count=-3)


def test_settings_are_stored_as_ints_and_floats_and_pickle():
    s = RenderSettings(vpl_count=np.int64(10), clamp=0, resolution=(np.int32(8), 4), spp=4)
    assert (type(s.vpl_count), type(s.clamp), type(s.resolution[0])) == (int, float, int)
    assert pickle.loads(pickle.dumps(s)) == s


@pytest.mark.parametrize("spp", [1, 2, 4, 6, 8, 9, 16])
def test_the_gather_grid_and_the_box_filter(spp):
    s = RenderSettings(resolution=(5, 3), spp=spp)
    cols, rows = sample_grid(spp)
    assert s.sample_grid == (cols, rows) and s.gather_grid == (5 * cols, 3 * rows)
    assert s.gather_points == 15 * spp
    values = np.arange(s.gather_points, dtype=np.float64)
    grid = values.reshape(3 * rows, 5 * cols)
    expected = np.array([[grid[y * rows:(y + 1) * rows, x * cols:(x + 1) * cols].mean()
                          for x in range(5)] for y in range(3)])
    np.testing.assert_array_equal(s.box_filter(values), expected)
    np.testing.assert_array_equal(s.box_filter(values, np.sum), expected * spp)


# The setting options each subcommand takes (the others it declares itself: truth's --spp).
TAKEN = {"render": tuple(SETTING_OPTIONS), "truth": ("resolution", "max_bounces", "seed"),
         "bench": ("vpl_count", "resolution"), "bench-rays": ("vpl_count",)}


def test_every_subcommand_takes_the_declared_setting_options():
    """The options are the declaration's (option string, type and metavar) wherever a
    subcommand takes them, and what was given maps back to the fields."""
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for command, settings in TAKEN.items():
        actions = {o: a for a in sub.choices[command]._actions for o in a.option_strings}
        for field in settings:
            o = SETTING_OPTIONS[field]
            assert actions[o.option].type is o.type and actions[o.option].metavar == o.metavar
    args = parser.parse_args(["render", "s.toml", "--vpls", "7", "--spp", "4", "--clamp", "0"])
    s = RenderSettings().with_options(args)
    assert (s.vpl_count, s.spp, s.clamp, s.resolution) == (7, 4, 0.0, (256, 256))


def test_options_beyond_the_settings_limits_are_one_line_errors_naming_the_option():
    p = argparse.ArgumentParser()
    add_setting_options(p, "resolution", "spp")
    args = p.parse_args(["--resolution", "9000x9000"])
    with pytest.raises(UserError, match=r"^options: --resolution 9000x9000 is larger than"):
        RenderSettings().with_options(args)


def test_truths_own_spp_is_not_a_gather_point_count():
    """`truth --spp` is Mitsuba's samples, declared by truth itself, not the setting."""
    args = build_parser().parse_args(["truth", "s.toml", "--spp", "1024"])
    assert RenderSettings().with_options(args).spp == 1


class _Log(io.StringIO):
    def isatty(self):
        return False


class _Terminal(_Log):
    def isatty(self):
        return True


def test_progress_redraws_at_most_once_a_second_off_a_terminal(monkeypatch):
    """A bar updated 2,000 times over ~2 s writes a few redraws into a log, many on a
    terminal (tqdm's own interval there)."""
    import time as time_module
    clock = [0.0]
    monkeypatch.setattr(time_module, "time", lambda: clock[0])
    import tqdm.std
    monkeypatch.setattr(tqdm.std, "time", lambda: clock[0])

    def redraws(stream) -> int:
        with progress_bar(total=2000, file=stream, miniters=1) as bar:
            for _ in range(2000):
                clock[0] += 0.001
                bar.update(1)
        return stream.getvalue().count("\r")

    log, term = redraws(_Log()), redraws(_Terminal())
    assert log <= 2 / NON_TERMINAL_INTERVAL_S + 3, log
    assert term > 10, term
