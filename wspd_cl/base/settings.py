"""The render settings: what every render of a scene takes besides the method and the devices.

A RenderSettings checks itself when it is made (an invalid one cannot exist), whether it comes
from a scene file, the command line or Python, and owns the grid of its gather points. The
command-line options that set it are declared once here (SETTING_OPTIONS), for every
subcommand that takes them."""
from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, fields

import numpy as np

from . import option_types
from .errors import UserError

MAX_SPP = 256                  # gather points per pixel, at most
MAX_PIXELS = 8192 * 8192       # pixels of an image, at most


class InvalidSetting(UserError):
    """A render setting out of its range: setting, the RenderSettings field; problem, what is
    wrong with its value ("must be positive, got 0"). The message names the setting as scene
    files do ("vpls must be positive, got 0"); RenderSettings.made puts the source before it."""

    def __init__(self, setting: str, problem: str, name: str | None = None):
        self.setting, self.problem = setting, problem
        super().__init__(f"{name or SCENE_FILE_NAMES.get(setting, setting)} {problem}")


# The settings as scene files (and messages) name them, where that is not the field's name.
SCENE_FILE_NAMES = {"vpl_count": "vpls"}


def sample_grid(spp: int) -> tuple[int, int]:
    """(cols, rows) of a pixel's strata, cols x rows = spp, as square as spp's divisors allow
    (cols >= rows): 16 -> (4, 4), 8 -> (4, 2), 2 -> (2, 1), 1 -> (1, 1)."""
    rows = max(r for r in range(1, math.isqrt(spp) + 1) if spp % r == 0)
    return spp // rows, rows


def _integer(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, np.integer))


@dataclass(frozen=True)
class RenderSettings:
    """vpl_count: number of virtual point lights (the scene file's and the command line's
    `vpls`); max_bounces: diffuse bounces per light path (0 = direct VPLs only); clamp: minimum
    VPL distance as a fraction of the scene's bounding-box diagonal; seed: RNG seed of the light
    paths and of the gather points' jitter; resolution: (width, height) in pixels; spp: gather
    points per pixel (tracing/gbuffer.py), the strata of a sample_grid(spp) grid over the pixel.

    Checked when made (InvalidSetting, a UserError, names the setting and the value) and stored
    as ints and floats."""
    vpl_count: int = 50000
    max_bounces: int = 2
    clamp: float = 0.01
    seed: int = 0
    resolution: tuple[int, int] = (256, 256)
    spp: int = 1

    def __post_init__(self):
        if not _integer(self.vpl_count) or self.vpl_count <= 0:
            raise InvalidSetting("vpl_count", f"must be positive, got {self.vpl_count}")
        if not _integer(self.max_bounces) or self.max_bounces < 0:
            raise InvalidSetting("max_bounces", f"must be >= 0, got {self.max_bounces}")
        if not (isinstance(self.clamp, (int, float, np.number)) and math.isfinite(self.clamp)
                and self.clamp >= 0):
            raise InvalidSetting("clamp", f"must be a finite number >= 0, got {self.clamp}")
        if not _integer(self.seed) or not 0 <= self.seed < 2**32:
            raise InvalidSetting("seed", f"must be in [0, 2^32), got {self.seed}")
        try:
            w, h = self.resolution
        except (TypeError, ValueError):
            raise InvalidSetting("resolution", f"must be (width, height), got {self.resolution!r}"
                                 ) from None
        if not (_integer(w) and _integer(h)) or w <= 0 or h <= 0:
            raise InvalidSetting("resolution", f"must be positive, got {w}x{h}")
        if w * h > MAX_PIXELS:
            raise InvalidSetting("resolution", f"{w}x{h} is larger than 8192x8192 pixels")
        if not _integer(self.spp) or not 1 <= self.spp <= MAX_SPP:
            raise InvalidSetting("spp", f"must be an integer from 1 to {MAX_SPP}, got "
                                 f"{self.spp!r}")
        for name, kind in (("vpl_count", int), ("max_bounces", int), ("clamp", float),
                           ("seed", int), ("spp", int)):
            object.__setattr__(self, name, kind(getattr(self, name)))
        object.__setattr__(self, "resolution", (int(w), int(h)))

    @classmethod
    def made(cls, source: str, names: dict[str, str] | None = None, **values) -> "RenderSettings":
        """RenderSettings(**values); an invalid value a UserError naming source (a file,
        "options") and the setting (names: field -> how source calls it, e.g. "--spp")."""
        try:
            return cls(**values)
        except InvalidSetting as exc:
            name = (names or {}).get(exc.setting, SCENE_FILE_NAMES.get(exc.setting, exc.setting))
            raise UserError(f"{source}: {name} {exc.problem}") from None

    def with_options(self, args: argparse.Namespace, source: str = "options") -> "RenderSettings":
        """These settings with the setting options given in args (those add_setting_options
        added to its parser); an invalid result a UserError naming the option."""
        given = {f: getattr(args, SETTING_OPTIONS[f].dest)
                 for f in getattr(args, SETTINGS_ADDED, ())
                 if getattr(args, SETTING_OPTIONS[f].dest) is not None}
        return self.made(source, {o.field: o.option for o in SETTING_OPTIONS.values()},
                         **{**{f.name: getattr(self, f.name) for f in fields(self)}, **given})

    @property
    def width(self) -> int:
        return self.resolution[0]

    @property
    def height(self) -> int:
        return self.resolution[1]

    @property
    def sample_grid(self) -> tuple[int, int]:
        """(cols, rows) of each pixel's strata (sample_grid(spp))."""
        return sample_grid(self.spp)

    @property
    def gather_grid(self) -> tuple[int, int]:
        """(width, height) of the grid of gather points: width x cols by height x rows."""
        cols, rows = self.sample_grid
        return self.width * cols, self.height * rows

    @property
    def gather_points(self) -> int:
        """The gather points of the image (the points every method shades)."""
        gw, gh = self.gather_grid
        return gw * gh

    def box_filter(self, values: np.ndarray, reduce=np.mean) -> np.ndarray:
        """Per pixel of the image, reduce (np.mean, np.sum) over its gather points: values
        (gather_points, ...) in gather-grid order -> (height, width, ...)."""
        cols, rows = self.sample_grid
        grid = values.reshape(self.height, rows, self.width, cols, *values.shape[1:])
        return reduce(grid, axis=(1, 3))


def check_resolution(resolution, source: str) -> tuple[int, int]:
    """resolution (width, height) checked as RenderSettings checks it, as ints; a UserError
    naming source otherwise."""
    return RenderSettings.made(source, resolution=tuple(resolution)).resolution


@dataclass(frozen=True)
class SettingOption:
    """A command-line option of a render setting: the field it sets, the option, its argparse
    type (base/option_types), metavar and help (what `render` says; a subcommand may say more)."""
    field: str
    option: str
    type: object
    metavar: str
    help: str

    @property
    def dest(self) -> str:
        return self.option.lstrip("-").replace("-", "_")


SETTING_OPTIONS = {o.field: o for o in (
    SettingOption("vpl_count", "--vpls", option_types.positive_int, "N",
                  "number of virtual point lights (scene default: 50000)"),
    SettingOption("max_bounces", "--max-bounces", option_types.nonneg_int, "B",
                  "diffuse bounces of the light paths, 0 = direct light only (default: 2)"),
    SettingOption("resolution", "--resolution", option_types.resolution, "WxH",
                  "image size in pixels (scene default: 256x256)"),
    SettingOption("spp", "--spp", option_types.int_range(1, MAX_SPP + 1), "N",
                  "gather points per pixel, stratified and jittered, the pixel their mean (a box "
                  "filter): anti-aliased edges; 1 is the pixel centre (scene default: 1; at most "
                  f"{MAX_SPP})"),
    SettingOption("seed", "--seed", option_types.seed, "S",
                  "seed of the light paths, of the gather points' jitter, of the clusters' "
                  "representatives and of slc's draws (default: 0)"),
    SettingOption("clamp", "--clamp", option_types.nonneg_float, "C",
                  "minimum VPL distance as a fraction of the scene's bounding-box diagonal "
                  "(default: 0.01); bounds the 1/d^2 spikes near VPLs"),
)}

DEVICE_HELP = "OpenCL device (see `wspd-cl devices`)"
SETTINGS_ADDED = "setting_options"     # the parsed arguments' record of the settings they set


def add_setting_options(parser, *settings: str, **overrides: dict) -> None:
    """Add the options of the named settings (RenderSettings fields, or "device") to parser, in
    the order given; overrides: per setting, add_argument keywords that replace the declared
    ones (a subcommand's own help, default or nargs)."""
    parser.set_defaults(**{SETTINGS_ADDED: tuple(s for s in settings if s in SETTING_OPTIONS)})
    for name in settings:
        kw = dict(overrides.get(name, {}))
        if name == "device":
            parser.add_argument("--device", metavar="SPEC", **{"help": DEVICE_HELP, **kw})
            continue
        o = SETTING_OPTIONS[name]
        parser.add_argument(o.option, **{"type": o.type, "metavar": o.metavar, "help": o.help,
                                         **kw})
