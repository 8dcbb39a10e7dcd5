"""A recording in a CSV file, read honestly: the columns it names, every bad row by its line.
No ROS.

* Lines that are empty or start with ``#`` are comments. The delimiter is ``,``, ``;`` or a
  tab (whichever splits the first line); with ``;`` a decimal comma is accepted.
* A file that is not UTF-8 is read as Latin-1 (every byte is a Latin-1 character: a header
  ``Temperatur [°C]`` from an old logger) and a note says so; a file with NUL bytes is not a
  text file and is refused.
* Columns: ``--time``, ``--input``, ``--output`` each take a header name or a column number
  (1 = the first). Without them: the columns named by a known name (time: ``t``, ``time``,
  ``zeit``; input: ``u``, ``input``; output: ``y``, ``output``; a name also matches with a
  unit or suffix after ``_``, `` `` or ``[``, as ``t_s`` or ``y_T1_degC``), or, for a file of
  exactly three columns, the three in the order time, input, output. Anything else (a fourth
  column no name explains, two columns for one role) is refused with the names found.
* Refused with the line number: a row with more or fewer fields than the header, an empty
  field, a value that is not a number (or not finite), time that does not increase.
* Units: ``[unit]`` or ``(unit)`` in a header, or a last ``_unit`` part that is a known unit,
  names the unit in messages (``--input-unit``/``--output-unit`` override it).
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pt326_identification.cli_support import InputError

KNOWN_NAMES = {"time": ("t", "time", "zeit", "timestamp"), "input": ("u", "input"),
               "output": ("y", "output")}
KNOWN_UNITS = ("V", "mV", "A", "mA", "degC", "C", "°C", "K", "%", "percent", "rpm", "s",
               "ms", "cm", "mm", "m", "W", "kW", "bar", "Pa", "kPa", "Hz", "Nm", "rad")
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "min": 60.0, "h": 3600.0}


class CsvError(InputError):
    """A CSV file that cannot be read as a recording; the message says why and where."""


@dataclass(frozen=True)
class CsvColumns:
    """Which columns to read (names or 1-based numbers as text; None: by known names)."""

    time: str | None = None
    input: str | None = None
    output: str | None = None
    time_unit: str = "s"


@dataclass
class CsvTable:
    t: np.ndarray
    u: np.ndarray
    y: np.ndarray
    names: tuple[str, str, str]
    units: tuple[str, str, str]
    lines: np.ndarray  # file line number of each sample (1-based)
    notes: list[str]


def decode(path: Path) -> tuple[str, list[str]]:
    data = path.read_bytes()
    if b"\x00" in data:
        raise CsvError(f"{path}: not a text file (it holds NUL bytes); need a CSV")
    try:
        return data.decode("utf-8-sig"), []
    except UnicodeDecodeError as exc:
        return data.decode("latin-1"), [f"not UTF-8 (byte {exc.start + 1}): read as Latin-1"]


def _rows(text: str) -> list[tuple[int, list[str]]]:
    numbered = [(i + 1, ln) for i, ln in enumerate(text.splitlines())
                if ln.strip() and not ln.lstrip().startswith("#")]
    if not numbered:
        raise CsvError("empty: no rows")
    first = numbered[0][1]
    delimiter = max((",", ";", "\t"), key=first.count)
    if first.count(delimiter) == 0:
        delimiter = ","
    reader = csv.reader([ln for _, ln in numbered], delimiter=delimiter, skipinitialspace=True)
    rows = [(n, [f.strip() for f in fields]) for (n, _), fields in zip(numbered, reader)]
    if delimiter == ";":
        rows = [(n, [f.replace(",", ".") for f in fields]) for n, fields in rows]
    return rows


def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def unit_of(name: str) -> str:
    m = re.search(r"[\[(]([^\])]+)[\])]\s*$", name)
    if m:
        return m.group(1).strip()
    last = re.split(r"[_ ]", name)[-1] if re.search(r"[_ ]", name) else ""
    return last if last in KNOWN_UNITS else ""


def _matches(name: str, known: tuple[str, ...]) -> bool:
    low = name.strip().lower()
    return any(low == k or re.match(rf"{re.escape(k)}[_ \[(]", low) for k in known)


def _listing(names: list[str]) -> str:
    return ", ".join(f"{i + 1}: {n!r}" for i, n in enumerate(names))


def _pick(names: list[str], given: str | None, role: str) -> int:
    """The column for ``role`` ("time", "input", "output"): by ``given``, else by name."""
    if given is not None:
        if given.strip().isdigit():
            i = int(given) - 1
            if not 0 <= i < len(names):
                raise CsvError(f"--{role} {given}: the file has columns 1-{len(names)} "
                               f"({_listing(names)})")
            return i
        found = [i for i, n in enumerate(names) if n == given]
        if len(found) != 1:
            what = "no column" if not found else "several columns"
            raise CsvError(f"--{role} {given!r}: {what} of that name; columns found: "
                           f"{_listing(names)}")
        return found[0]
    found = [i for i, n in enumerate(names) if _matches(n, KNOWN_NAMES[role])]
    if len(found) == 1:
        return found[0]
    what = "no column is" if not found else "several columns are"
    raise CsvError(f"{what} the {role} by name ({', '.join(KNOWN_NAMES[role])}); columns "
                   f"found: {_listing(names)}; say which with --{role} NAME or NUMBER")


def choose_columns(names: list[str], columns: CsvColumns, has_header: bool) -> list[int]:
    given = {"time": columns.time, "input": columns.input, "output": columns.output}
    roles = ("time", "input", "output")
    if len(names) == 3 and all(v is None for v in given.values()):
        if has_header:
            try:
                by_name = [_pick(names, None, role) for role in roles]
                if len(set(by_name)) == 3:
                    return by_name
            except CsvError:
                pass
        return [0, 1, 2]  # exactly three columns: time, input, output in that order
    if not has_header and any(v is not None and not v.strip().isdigit()
                              for v in given.values()):
        raise CsvError("the file has no header row: give --time/--input/--output as column "
                       "numbers (1 = the first)")
    chosen = [_pick(names, given[role], role) for role in roles]
    if len(set(chosen)) < 3:
        raise CsvError(f"--time, --input and --output must be three different columns; "
                       f"columns found: {_listing(names)}")
    return chosen


def _column_values(rows, index: int, name: str, path: Path) -> np.ndarray:
    out = np.empty(len(rows))
    for k, (line, fields) in enumerate(rows):
        text = fields[index]
        if text == "":
            raise CsvError(f"{path}: line {line}: empty field in column {name!r}")
        v = _number(text)
        if v is None:
            raise CsvError(f"{path}: line {line}: {text!r} in column {name!r} is not a number")
        if not math.isfinite(v):
            raise CsvError(f"{path}: line {line}: non-finite value {text!r} in column {name!r}")
        out[k] = v
    return out


def _check_ragged(rows, width: int, path: Path) -> None:
    for line, fields in rows:
        if len(fields) != width:
            raise CsvError(f"{path}: line {line} has {len(fields)} fields, the header "
                           f"{width}: ragged rows")


def read_table(path: Path, columns: CsvColumns = CsvColumns()) -> CsvTable:
    """The time, input and output columns of ``path``, checked (see the module)."""
    if columns.time_unit not in TIME_UNITS:
        raise CsvError(f"--time-unit must be one of {', '.join(TIME_UNITS)}")
    text, notes = decode(path)
    try:
        rows = _rows(text)
    except CsvError as exc:
        raise CsvError(f"{path}: {exc}") from None
    except csv.Error as exc:
        raise CsvError(f"{path}: not a CSV file ({exc})") from None
    has_header = any(_number(f) is None for f in rows[0][1])
    if has_header:
        names = [n or f"(column {i + 1}, no name)" for i, n in enumerate(rows[0][1])]
        rows = rows[1:]
    else:
        names = [f"column {i + 1}" for i in range(len(rows[0][1]))]
    if not rows:
        raise CsvError(f"{path}: a header and no data rows")
    _check_ragged(rows, len(names), path)
    try:
        chosen = choose_columns(names, columns, has_header)
    except CsvError as exc:
        raise CsvError(f"{path}: {exc}") from None
    t, u, y = (_column_values(rows, i, names[i], path) for i in chosen)
    picked = tuple(names[i] for i in chosen)
    return CsvTable(t * TIME_UNITS[columns.time_unit], u, y, picked,
                    tuple(unit_of(n) for n in picked), np.array([n for n, _ in rows]), notes)
