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
    with open(path, newline="") as f:
        for lineno, row in enumerate(csv.reader(f), start=1):
            if not row or not "".join(row).strip() or row[0].lstrip().startswith("#"):
                continue
            cells = [c.strip() for c in row]
            if not header_seen:
                if tuple(cells) != columns:
                    raise ValueError(f"{path}:{lineno}: header must be {','.join(columns)}, "
                                     f"got {','.join(cells)}")
                header_seen = True
                continue
            if len(cells) != len(columns):
                raise ValueError(f"{path}:{lineno}: expected {len(columns)} columns, got {len(cells)}")
            try:
                vals = [float(c) for c in cells]
            except ValueError:
                raise ValueError(f"{path}:{lineno}: non-numeric value in {','.join(cells)}") from None
            if not all(math.isfinite(v) for v in vals):
                raise ValueError(f"{path}:{lineno}: non-finite value in {','.join(cells)}")
            yield lineno, vals
    if not header_seen:
        raise ValueError(f"{path}: empty file, expected header {','.join(columns)}")
