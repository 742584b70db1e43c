"""Reading the project's small numeric CSV tables (wind soundings, aero samples).

One format everywhere: a header line naming the columns, then one row of numbers per line; blank lines
and lines starting with '#' are skipped. Every problem is reported as ``file:line: what``.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path


def read_numeric_rows(path, columns):
    """Yield ``(lineno, values)`` for each data row of the CSV at `path` whose header must be `columns`.

    Raises ValueError naming the file and line for a wrong header, a wrong column count, a non-numeric or a
    non-finite value, and for a file without a header.
    """
    path = Path(path)
    columns = tuple(columns)
    header_seen = False
    lineno = 0
    with open(path, newline="", encoding="utf-8-sig") as f:
        try:
            for lineno, vals in _rows(path, columns, f):
                if vals is None:
                    header_seen = True
                    continue
                yield lineno, vals
        except UnicodeDecodeError:
            raise ValueError(f"{path}:{lineno + 1}: not UTF-8 text (a CSV of numbers expected)") from None
        except csv.Error as err:            # e.g. a field over csv's size limit, a NUL byte
            raise ValueError(f"{path}:{lineno + 1}: not a CSV table ({err})") from None
    if not header_seen:
        raise ValueError(f"{path}: empty file, expected header {','.join(columns)}")


def _cells(cells):
    text = ",".join(cells)
    return text if len(text) <= 80 else text[:77] + "..."


def _rows(path, columns, f):
    """(lineno, values) per data row of the open file `f`; (lineno, None) for the header."""
    header_seen = False
    for lineno, row in enumerate(csv.reader(f), start=1):
        if not row or not "".join(row).strip() or row[0].lstrip().startswith("#"):
            continue
        cells = [c.strip() for c in row]
        if not header_seen:
            if tuple(cells) != columns:
                raise ValueError(f"{path}:{lineno}: header must be {','.join(columns)}, got {_cells(cells)}")
            header_seen = True
            yield lineno, None
            continue
        if len(cells) != len(columns):
            raise ValueError(f"{path}:{lineno}: expected {len(columns)} columns, got {len(cells)}")
        try:
            vals = [float(c) for c in cells]
        except ValueError:
            raise ValueError(f"{path}:{lineno}: non-numeric value in {_cells(cells)}") from None
        if not all(math.isfinite(v) for v in vals):
            raise ValueError(f"{path}:{lineno}: non-finite value in {_cells(cells)}")
        yield lineno, vals
