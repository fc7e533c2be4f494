"""Reading the package's small input tables: CSV files whose header names each column with its unit
(aerodynamic coefficients, thrust profiles). ``#`` lines are comments (kept: they name the source);
every error names the file, the line and the column."""

import csv
import math
import re

import numpy as np

COLUMN = re.compile(r"^\s*([A-Za-z_]\w*)\s*(?:\[\s*([^\]]*?)\s*\])?\s*$")
"""A header cell: ``name`` or ``name [unit]`` (group 1 the name, group 2 the unit or None)."""


def read_rows(path, example):
    """(header cells, header line, [(line, cells)], comments) of ``path``; blank lines skipped. ``example``:
    a header to quote when the file has none."""
    comments, rows, header, header_line = [], [], None, 0
    try:
        f = open(path, newline="", encoding="utf-8")
    except OSError as e:
        raise ValueError(f"{path}: cannot read the table ({e.strerror})") from None
    with f:
        for line, row in enumerate(csv.reader(f), start=1):
            if not row or not "".join(row).strip():
                continue
            if row[0].lstrip().startswith("#"):
                comments.append(",".join(row).lstrip()[1:].strip())
            elif header is None:
                header, header_line = row, line
            else:
                rows.append((line, row))
    if header is None:
        raise ValueError(f"{path}: no header line (columns with units, e.g. '{example}')")
    return header, header_line, rows, comments


def numbers(path, header, header_line, rows):
    """The data rows as a (rows, columns) float array: each row as wide as the header, each cell a finite
    number."""
    if not rows:
        raise ValueError(f"{path}: no data rows after the header (line {header_line})")
    data = np.empty((len(rows), len(header)))
    for r, (line, row) in enumerate(rows):
        if len(row) != len(header):
            raise ValueError(f"{path}:{line}: {len(row)} values, the header has {len(header)} columns")
        for k, cell in enumerate(row):
            try:
                v = float(cell)
            except ValueError:
                raise ValueError(f"{path}:{line}: column {k + 1} '{header[k].strip()}' must be a number, got "
                                 f"{cell.strip()!r}") from None
            if not math.isfinite(v):
                raise ValueError(f"{path}:{line}: column {k + 1} '{header[k].strip()}' must be finite, got "
                                 f"{cell.strip()!r}")
            data[r, k] = v
    return data
