"""A method's parameters, declared once beside the method (pbrt-v4's ParameterDictionary,
Mitsuba 3's Properties): the name, the default, the kind and range, the help, how the command
line reads it and the values the bench sweeps. A declaration is also the method's dataclass
field (`error: float = ERROR.field()`), and ShadingMethod.__post_init__ casts and checks every
declared field by it (Param.checked). `wspd-cl render`'s method options (their argparse types
checking the same range), `make_method`'s check of what a method takes, `wspd-cl bench`'s knob
options and the README's methods table are all made from these declarations
(methods/__init__.py)."""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..base.errors import UserError
from ..base.option_types import checked_text

KINDS = (bool, int, float, str)      # (bool first: a bool is an int too)
_KIND_WORDS = {int: "a whole number", float: "a finite number", bool: "True or False",
               str: "a string"}


@dataclass(frozen=True)
class Param:
    """One parameter: name, make_method's keyword and the method's field (the command line's
    --name, with dashes); default; help, the command line's text after the names of the methods
    that take it ("{default}", "{lo}" and "{hi}" are replaced by the default and the range).

    The cast and the check (checked): kind, int, float, bool or str (default: the default's
    type; None, with a default of None: the value is taken as given, e.g. a host function);
    lo and hi, the least and the largest value (inclusive; None: no bound); choices, the values
    a str takes; must, what the errors say the value must be (default: from kind and range, e.g.
    "must be a whole number >= 1"; it may name "{lo}" and "{hi}"). An error names the option
    and the value: "--max-cut must be >= 1, got 0".

    On the command line (`wspd-cl render`) when metavar or choices or flag is set: metavar, a
    value read by an argparse type made from kind and range (type, base.option_types); choices;
    flag, for a boolean: the option that sets the opposite of the default (e.g.
    --no-shared-visibility). Parameters without any are Python-only (diagnostic records, a host
    tree builder).

    bench: "knob", the parameter the bench sweeps, over sweep (the full plan) or quick_sweep
    (--quick), the default always added; "fixed", one value per run (the default unless given);
    "" not a bench option. bench_label: how the bench's help names it ("eps values")."""
    name: str
    default: object
    help: str = ""
    kind: type | None = None
    lo: float | None = None
    hi: float | None = None
    choices: tuple | None = None
    must: str = ""
    metavar: str | None = None
    flag: str | None = None
    bench: str = ""
    sweep: tuple = ()
    quick_sweep: tuple = ()
    bench_label: str = ""
    type: Callable | None = dataclasses.field(default=None, init=False, repr=False,
                                              compare=False)

    def __post_init__(self):
        if self.kind is None and self.default is not None:
            object.__setattr__(self, "kind", next((k for k in KINDS if isinstance(self.default, k)), None))
        if self.kind not in (None, *KINDS):
            raise ValueError(f"Param {self.name}: kind is one of bool, int, float, str, not "
                             f"{self.kind!r}")
        if self.bench not in ("", "knob", "fixed"):
            raise ValueError(f"Param {self.name}: bench is 'knob', 'fixed' or '', not "
                             f"{self.bench!r}")
        if self.bench and (self.kind not in (int, float) or self.metavar is None
                           or not self.bench_label):
            raise ValueError(f"Param {self.name}: a bench parameter is a number with a metavar "
                             "and a bench_label")
        if self.kind is not None and self.default is not None:
            try:
                self.checked(self.default)
            except UserError as exc:
                raise ValueError(f"Param {self.name}: the default fails its check "
                                 f"({exc})") from None
        if self.metavar is not None and self.kind in (int, float):
            object.__setattr__(self, "type", checked_text(self.kind, self.failure))

    def field(self):
        """The method's dataclass field of this parameter: its default, and this declaration
        (ShadingMethod.params reads them back)."""
        return dataclasses.field(default=self.default, metadata={"param": self})

    @property
    def option(self) -> str:
        """The command-line option: --name (dashes), or the flag."""
        return self.flag or "--" + self.name.replace("_", "-")

    @property
    def on_cli(self) -> bool:
        return self.metavar is not None or self.choices is not None or self.flag is not None

    @property
    def label(self) -> str:
        """How errors name it: its option, or for a Python-only parameter its name."""
        return self.option if self.on_cli else self.name

    @property
    def requirement(self) -> str:
        """What a value must be, for the errors: "must be >= 1", "must lie in [1e-09, 1e+09]"."""
        if self.must:
            return self.must.format(lo=self.lo, hi=self.hi)
        if self.choices is not None:
            return f"must be one of {', '.join(map(str, self.choices))}"
        what = _KIND_WORDS[self.kind]
        if self.lo is not None and self.hi is not None:
            if self.kind is float:
                return f"must lie in [{self.lo:g}, {self.hi:g}]"
            return f"must be {what} from {self.lo:g} to {self.hi:g}"
        if self.lo is not None:
            return f"must be {what} >= {self.lo:g}"
        if self.hi is not None:
            return f"must be {what} <= {self.hi:g}"
        return f"must be {what}"

    def failure(self, value) -> str | None:
        """None where value (already of kind) is in the range and the choices, else the
        requirement it fails (the argparse type's check, and checked's)."""
        fails = ((self.lo is not None and value < self.lo)
                 or (self.hi is not None and value > self.hi)
                 or (self.choices is not None and value not in self.choices))
        return self.requirement if fails else None

    def _as_kind(self, value):
        """value as kind (int: a whole number, also a float such as the bench's knob 16.0;
        float: a finite number; neither a bool nor a string), or None where it is none."""
        if self.kind is bool:
            return bool(value)
        if self.kind is str:
            return str(value) if isinstance(value, str) else None
        if (not isinstance(value, (int, float, np.integer, np.floating))
                or isinstance(value, bool) or not math.isfinite(value)):
            return None
        if self.kind is int:
            return int(value) if value == int(value) else None
        return float(value)

    def checked(self, value):
        """value cast to kind and checked against the range and the choices; a one-line
        UserError naming the option otherwise (kind None: value as given)."""
        if self.kind is None:
            return value
        v = self._as_kind(value)
        if v is None or self.failure(v) is not None:
            shown = repr(value) if isinstance(value, str) else str(value)
            raise UserError(f"{self.label} {self.requirement}, got {shown}")
        return v

    def cli_help(self, takers: list[str]) -> str:
        """The option's help: the methods that take it, then the help with its default and
        range."""
        return f"{' / '.join(takers)}: " + self.help.format(default=self.default, lo=self.lo,
                                                           hi=self.hi)

    def argparse_kwargs(self, takers: list[str]) -> dict:
        """add_argument's keywords for `wspd-cl render` (default None: the method's own)."""
        if self.flag is not None:
            return {"dest": self.name, "action": "store_const", "const": not self.default,
                    "help": self.cli_help(takers)}
        kw = {"help": self.cli_help(takers)}
        if self.type is not None:
            kw["type"] = self.type
        if self.choices is not None:
            kw["choices"] = self.choices
        if self.metavar is not None:
            kw["metavar"] = self.metavar
        return kw

    def usage(self) -> str:
        """How the README's table shows it: `--name default`, or the flag."""
        return f"`{self.flag}`" if self.flag else f"`{self.option} {self.default}`"


class DeclaredParams:
    """ShadingMethod.params: the Params of a method class's fields (those made by Param.field),
    in field order; a field whose Param has another name is a TypeError."""

    def __get__(self, obj, cls) -> tuple[Param, ...]:
        if not dataclasses.is_dataclass(cls):
            return ()
        params = []
        for f in dataclasses.fields(cls):
            p = f.metadata.get("param")
            if p is not None:
                if p.name != f.name:
                    raise TypeError(f"{cls.__name__}.{f.name} is declared by Param {p.name!r}")
                params.append(p)
        return tuple(params)


def english_list(words: list[str]) -> str:
    """'a', 'a and b', 'a, b and c'."""
    return words[0] if len(words) == 1 else f"{', '.join(words[:-1])} and {words[-1]}"
