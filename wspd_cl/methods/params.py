"""A method's parameters, declared once beside the method (pbrt-v4's ParameterDictionary,
Mitsuba 3's Properties): the name, the default, the help, how the command line reads it and
the values the bench sweeps. `wspd-cl render`'s method options, `make_method`'s check of what a
method takes, `wspd-cl bench`'s knob options and the README's methods table are all made from
these declarations (methods/__init__.py)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable


@dataclass(frozen=True)
class Param:
    """One parameter: name, make_method's keyword and the method's field (the command line's
    --name, with dashes); default; help, the command line's text after the names of the methods
    that take it ("{default}" is replaced by the default).

    On the command line (`wspd-cl render`) when type or choices or flag is set: type, argparse's
    type (it checks and converts the text; base.option_types); metavar; choices; flag, for a
    boolean: the option that sets the opposite of the default (e.g. --no-shared-visibility).
    Parameters without any are Python-only (diagnostic records, a host tree builder).

    bench: "knob", the parameter the bench sweeps, over sweep (the full plan) or quick_sweep
    (--quick), the default always added; "fixed", one value per run (the default unless given);
    "" not a bench option. bench_label: how the bench's help names it ("eps values")."""
    name: str
    default: object
    help: str = ""
    type: Callable | None = None
    metavar: str | None = None
    choices: tuple | None = None
    flag: str | None = None
    bench: str = ""
    sweep: tuple = ()
    quick_sweep: tuple = ()
    bench_label: str = ""

    def __post_init__(self):
        if self.bench not in ("", "knob", "fixed"):
            raise ValueError(f"Param {self.name}: bench is 'knob', 'fixed' or '', not {self.bench!r}")
        if self.bench and (self.type is None or not self.bench_label):
            raise ValueError(f"Param {self.name}: a bench parameter needs a type and a bench_label")

    @property
    def option(self) -> str:
        """The command-line option: --name (dashes), or the flag."""
        return self.flag or "--" + self.name.replace("_", "-")

    @property
    def on_cli(self) -> bool:
        return self.type is not None or self.choices is not None or self.flag is not None

    def cli_help(self, takers: list[str]) -> str:
        """The option's help: the methods that take it, then the help with its default."""
        return f"{' / '.join(takers)}: " + self.help.format(default=self.default)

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


def english_list(words: list[str]) -> str:
    """'a', 'a and b', 'a, b and c'."""
    return words[0] if len(words) == 1 else f"{', '.join(words[:-1])} and {words[-1]}"
