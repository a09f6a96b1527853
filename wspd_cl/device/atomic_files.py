"""Files that other processes may read while they are written: each written whole or not at all."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path


def replace_file(path: Path, text: str) -> None:
    """Write text to path atomically: to a temporary file in its folder (named .NAME.*.tmp),
    then renamed over it, so that a reader sees the old file or the new one, never a part; the
    temporary file is removed if that fails."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
