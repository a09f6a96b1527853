"""Progress bars (tqdm) that do not flood a log: on a terminal tqdm's own redraws (every 0.1 s
at most), elsewhere (a pipe, a file, a CI log) at most one redraw a second."""
from __future__ import annotations

import sys

NON_TERMINAL_INTERVAL_S = 1.0    # seconds between redraws when stderr is not a terminal


def progress_bar(*, disable: bool = False, file=None, **kwargs):
    """A tqdm bar on file (default: stderr) with kwargs (total, unit, desc, ...); redrawn at
    most once per NON_TERMINAL_INTERVAL_S where file is not a terminal."""
    from tqdm import tqdm
    file = sys.stderr if file is None else file
    isatty = getattr(file, "isatty", None)
    if not (isatty and isatty()):
        kwargs.setdefault("mininterval", NON_TERMINAL_INTERVAL_S)
    return tqdm(file=file, disable=disable, **kwargs)
