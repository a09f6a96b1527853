"""argparse types of the `wspd-cl` options: each parses one value or raises ArgumentTypeError
with a message naming what was expected (argparse prefixes the option's name)."""
from __future__ import annotations

import argparse
import math
import re


def resolution(text: str) -> tuple[int, int]:
    """WIDTHxHEIGHT in pixels, both positive: (width, height)."""
    m = re.fullmatch(r"\s*(-?\d+)\s*[xX]\s*(-?\d+)\s*", text)
    if not m:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT (e.g. 512x512), got '{text}'")
    w, h = int(m.group(1)), int(m.group(2))
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"width and height must be positive, got '{text}'")
    return w, h


def integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got '{text}'") from None


def int_range(low: int, high: int | None = None):
    """An argparse type: an integer in [low, high)."""
    def parse(text: str) -> int:
        v = integer(text)
        if v < low:
            raise argparse.ArgumentTypeError(f"must be >= {low}, got {v}")
        if high is not None and v >= high:
            raise argparse.ArgumentTypeError(f"must be < {high}, got {v}")
        return v
    return parse


positive_int, nonneg_int, seed = int_range(1), int_range(0), int_range(0, 2**32)



def finite_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got '{text}'") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be finite, got '{text}'")
    return v


def float_range(low: float, strict: bool):
    """An argparse type: a finite number > low (strict) or >= low."""
    def parse(text: str) -> float:
        v = finite_float(text)
        if v < low or (strict and v == low):
            raise argparse.ArgumentTypeError(f"must be {'>' if strict else '>='} {low:g}, got {v}")
        return v
    return parse


nonneg_float, positive_float = float_range(0.0, strict=False), float_range(0.0, strict=True)


def exposure(text: str) -> float:
    """An exposure in EV, in [-100, 100]."""
    v = finite_float(text)
    if abs(v) > 100:       # 2^100 already turns any radiance white or black
        raise argparse.ArgumentTypeError(f"must lie in [-100, 100], got {v:g}")
    return v


def checked_text(kind: type, failure):
    """An argparse type: the text as kind (int: an integer; float: a finite number), then
    failure(value): None where the value is fine, else what it must be ("must be >= 1"), the
    error. (A method parameter's, from its declaration: methods/params.py.)"""
    read = {int: integer, float: finite_float}[kind]

    def parse(text: str):
        v = read(text)
        problem = failure(v)
        if problem is not None:
            raise argparse.ArgumentTypeError(f"{problem}, got {v}")
        return v
    return parse
