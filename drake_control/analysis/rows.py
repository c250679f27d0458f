"""The results file of a sweep: one CSV row per finished point, appended and
flushed as the point finishes.

The file is self-contained:

* line 1 is ``# drake-control sweep design: {JSON}``, the design's identity
  (`Design.identity`: the base config as YAML, the varied keys with their
  values or distributions, ``--seeds``, ``--samples``, ``--seed``). A header
  line rather than a file beside it, so that the rows cannot be separated
  from their design: ``--resume FILE`` rebuilds the design from it, or
  compares it with the design it is given and refuses another, naming the
  first difference;
* line 2 names the columns: ``point`` (the point's index in the design), the
  varied keys, ``sample`` and ``seed`` where the design has them, ``status``,
  ``point_wall_time_s``, then every metric of `METRICS`;
* then one line per finished point, in the order the points finish, each
  flushed at once: a Ctrl-C, a lost scheduler, a crash or a killed client
  loses no finished point (a line cut short by a killed process is dropped
  on ``--resume``). When every point is in, the file is rewritten once in
  design order (a new file renamed over it).

Floats are written with ``repr``, the shortest text that reads back as the
same double, and read back with ``float``: the rows of a resumed study equal
those of an uninterrupted one bit for bit. An empty cell is a metric the
point does not have (a failed point has none). The varied values are written
as text (JSON for lists, true, false, null); `read_rows` takes them from the
design, with their types. With pandas: ``pandas.read_csv(FILE, skiprows=1)``.
"""

from __future__ import annotations

import csv
import json
import os
import time
from pathlib import Path

from drake_control.analysis.designs import Design, difference
from drake_control.errors import InputError
from drake_control.scenarios.results import METRICS

HEADER = "# drake-control sweep design: "
"""The start of a results file's first line; the design's identity follows as JSON."""

POINT, STATUS, WALL_TIME = "point", "status", "point_wall_time_s"
"""The columns every row has besides the varied values and the metrics."""

STATUS_OK = "ok"
"""The status of a point that ran; else "diverged: ..." or "error: ..."."""


def columns(design: Design) -> list[str]:
    """The columns of `design`'s results file."""
    return [POINT, *design.keys(), STATUS, WALL_TIME, *METRICS]


def _cell(value) -> str:
    """A value as its cell: repr for floats, the text for strings, JSON else."""
    if value is None:
        return "null"
    if isinstance(value, float):
        return repr(float(value))
    if isinstance(value, str):
        return value
    return json.dumps(value, default=str)


class ResultsFile:
    """The results file of one study: appends each finished row and flushes it.

    With `resume`, the file must exist and hold the same design; its rows are
    `finished` (by point index) and new rows go after them. Otherwise the file
    is created (or emptied) with the header.
    """

    def __init__(self, path: str | Path, design: Design, resume: bool = False):
        self.path, self.design, self.created = Path(path), design, not resume
        self.finished: dict[int, dict] = {}
        if resume:
            identity, self.columns, records, end = _read(self.path, "--resume ")
            why = difference(identity, design.identity())
            if why is not None:
                raise InputError(f"--resume {self.path}: the file holds another design: {why}")
            self.finished = {int(r[POINT]): _row(design, r) for r in records}
            with open(self.path, "r+b") as stream:
                stream.truncate(end)  # a last line cut short by a killed process
        else:
            self.columns = columns(design)
            with open(self.path, "w", newline="") as stream:
                stream.write(HEADER + json.dumps(design.identity()) + "\n")
                csv.writer(stream, lineterminator="\n").writerow(self.columns)
        self.count = len(self.finished)
        self._stream = open(self.path, "a", newline="")
        self._writer = csv.writer(self._stream, lineterminator="\n")

    def append(self, row: dict):
        """Writes `row` (with its ``point``) as one line and flushes it."""
        self._writer.writerow([_cell(row[c]) if c in row else "" for c in self.columns])
        self._stream.flush()
        self.count += 1

    def close(self, discard_empty: bool = False):
        """Closes the file; if every point of the design is in, rewrites it in
        design order; with `discard_empty`, removes a file this call created
        that has no row."""
        if self._stream.closed:
            return
        self._stream.close()
        if discard_empty and self.created and self.count == 0:
            self.path.unlink()
        elif self.count >= len(self.design.points):
            _sort(self.path)


def _read(path: Path, origin: str = "") -> tuple[dict, list[str], list[dict], int]:
    """(identity, columns, records, the length of its complete lines) of a
    results file; InputError, one line (`origin` first), for what is not one."""
    try:
        data = path.read_bytes()
    except OSError as error:
        raise InputError(f"{origin}{path}: cannot be read ({error.strerror or error})") from None
    end = data.rfind(b"\n") + 1
    lines = data[:end].decode(errors="replace").splitlines()
    if len(lines) < 2 or not lines[0].startswith(HEADER):
        raise InputError(f"{origin}{path}: not a results file of drake-control sweep")
    try:
        identity = json.loads(lines[0][len(HEADER) :])
    except json.JSONDecodeError:
        raise InputError(f"{origin}{path}: its design line is not JSON") from None
    names, *rows = csv.reader(lines[1:])
    records = []
    for number, row in enumerate(rows, start=3):
        if len(row) != len(names) or not row[0].isdigit():
            raise InputError(f"{origin}{path}: line {number} is not a row of its columns")
        records.append(dict(zip(names, row, strict=True)))
    return identity, names, records, end


def _row(design: Design, record: dict) -> dict:
    """The row of a file's `record`: the point's values from `design`, the
    status, floats for the wall time and the metrics (an empty cell: none)."""
    index = int(record[POINT])
    row = {POINT: index, **design.points[index].values, STATUS: record[STATUS]}
    for name, text in record.items():
        if name == WALL_TIME or (name in METRICS and text != ""):
            row[name] = float(text)
    return row


def _sort(path: Path):
    """Rewrites a complete results file in design order (one row per point)."""
    head, names, *records = path.read_text().splitlines(keepends=True)
    rows = {}
    for line in records:
        rows.setdefault(int(next(csv.reader([line]))[0]), line)
    temporary = path.with_name(path.name + ".sorting")
    temporary.write_text(head + names + "".join(rows[i] for i in sorted(rows)))
    os.replace(temporary, path)


def default_path(design: Design) -> Path:
    """A new results file here: ``sweep-<law>-<date>-<time>.csv``."""
    stem = f"sweep-{design.base.controller}-{time.strftime('%Y%m%d-%H%M%S')}"
    path, number = Path(f"{stem}.csv"), 1
    while path.exists():
        number += 1
        path = Path(f"{stem}-{number}.csv")
    return path


def read_design(path: str | Path, origin: str = "") -> Design:
    """The design a results file was written for (InputError, `origin` first,
    for what is not a results file)."""
    identity, *_ = _read(Path(path), origin)
    return Design.from_identity(identity)


def read_rows(path: str | Path, design: Design | None = None) -> list[dict]:
    """The rows of a results file, in design order: each point's values (from
    the design) with their types, its status, wall time and metrics."""
    identity, _, records, _ = _read(Path(path))
    design = design or Design.from_identity(identity)
    rows = {int(r[POINT]): _row(design, r) for r in records}
    return [rows[i] for i in sorted(rows)]
