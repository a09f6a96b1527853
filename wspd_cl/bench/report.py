"""Writing the benches' pages: markdown tables, records as CSV and JSON, and the results page
(docs/results.md) as sections between HTML-comment markers, so that each bench rewrites its own
section and keeps the others (and the hand-written discussion) as they are."""
from __future__ import annotations

import csv
import io
import json
from pathlib import Path

DISCUSSION_START = "<!-- discussion: hand-written, kept when wspd-cl bench regenerates this page -->"
DISCUSSION_END = "<!-- /discussion -->"
STABILITY_START = "<!-- stability: written by wspd-cl bench --stress, kept by wspd-cl bench -->"
STABILITY_END = "<!-- /stability -->"
DEVICES_START = ("<!-- devices: written by wspd-cl bench --devices, kept by wspd-cl bench and "
                 "bench --stress -->")
DEVICES_END = "<!-- /devices -->"
TRUTH_START = "<!-- truth: written by wspd-cl bench --truth, kept by the other benches -->"
TRUTH_END = "<!-- /truth -->"
NO_TRUTH = ("\n## Against the path-traced truth (Mitsuba 3)\n\n(Not measured yet: run "
            "`wspd-cl bench --truth`.)\n")
SAMPLES_START = "<!-- samples: written by wspd-cl bench --samples, kept by the other benches -->"
SAMPLES_END = "<!-- /samples -->"
NO_SAMPLES = ("\n## Samples per pixel (--spp)\n\n(Not measured yet: run "
              "`wspd-cl bench --samples`.)\n")
RESOLUTIONS_START = ("<!-- resolutions: written by wspd-cl bench --resolutions, kept by the "
                     "other benches -->")
RESOLUTIONS_END = "<!-- /resolutions -->"
NO_RESOLUTIONS = ("\n## Resolutions\n\n(Not measured yet: run `wspd-cl bench --resolutions`.)\n")
FAMILY_START = "<!-- family: written by wspd-cl bench --family, kept by the other benches -->"
FAMILY_END = "<!-- /family -->"
NO_FAMILY = "\n## Scene family\n\n(Not measured yet: run `wspd-cl bench --family`.)\n"
NO_DEVICES = "\n## Devices\n\n(Not measured yet: run `wspd-cl bench --devices`.)\n"
NO_DISCUSSION = "\n## Discussion\n\n(Not written yet: what the figures above mean.)\n"
NO_STABILITY = "\n## Stability\n\n(Not measured yet: run `wspd-cl bench --stress`.)\n"
EMPTY_PAGE = ("# Results: speed against accuracy\n\n(The main results are not measured yet: run "
              "`wspd-cl bench`.)\n")


def markdown_table(header: list[str], rows: list[list]) -> list[str]:
    """Markdown table lines; the first column left-aligned, the others right-aligned."""
    return ["| " + " | ".join(header) + " |",
            "| --- | " + " | ".join("---:" for _ in header[1:]) + " |"] + \
        ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]


def number(x, spec=".4f") -> str:
    """x formatted with spec, "-" for None (a metric that was not measured)."""
    return "-" if x is None else format(x, spec)


def records_csv(records: list[dict], columns: list[str]) -> str:
    """CSV text of records (flat dicts): one row each, the given columns (None: empty)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, columns, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in records:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in columns})
    return buf.getvalue()


def json_text(data) -> str:
    """The JSON files' text: indented one space, a final newline."""
    return json.dumps(data, indent=1) + "\n"


def kept_block(path: Path, start: str, end: str, default: str) -> str:
    """The text between the markers start and end of an existing page (default when none)."""
    if path.is_file():
        text = path.read_text()
        if start in text and end in text:
            return text.split(start, 1)[1].split(end, 1)[0]
    return default


def with_block(page: str, start: str, end: str, block: str) -> str:
    """page with the text between the markers replaced by block (appended when missing)."""
    if start in page and end in page:
        head, rest = page.split(start, 1)
        return head + start + block + end + rest.split(end, 1)[1]
    return page.rstrip("\n") + "\n\n" + start + block + end + "\n"


def write_section(path: Path, start: str, end: str, block: str, files: dict) -> list[Path]:
    """The results page (path) with the section between the markers start and end replaced by
    block (the page is created when missing, the rest of it is kept), and the files of the
    assets folder, {name: writer(temporary path)}; all renamed into place together."""
    from ..images.files import atomic_outputs
    folder = path.with_suffix("")
    folder.mkdir(exist_ok=True)
    paths = [path] + [folder / name for name in files]
    page = path.read_text() if path.is_file() else EMPTY_PAGE
    with atomic_outputs(*paths) as tmps:
        for writer, tmp in zip(files.values(), tmps[1:]):
            writer(tmp)
        tmps[0].write_text(with_block(page, start, end, block))
    return paths
