"""Total-station survey CSV: ``id,E,N,H,code`` in the campaign CRS, metres."""

from __future__ import annotations

from os import PathLike

import numpy as np
import pandas as pd

from .errors import InputError

SURVEY_COLUMNS = ("id", "E", "N", "H", "code")
#: Codes the workflow gives a meaning to; other (free-text) codes are kept as they are.
KNOWN_CODES = ("wall", "corner", "opening", "ledge", "gcp")


def read_survey(path: str | PathLike[str]) -> pd.DataFrame:
    """Read and check a survey CSV.

    Returns a DataFrame with ``id`` (str), ``E, N, H`` (float64, metres) and
    ``code`` (str). Raises :class:`InputError` naming the file, the line and the
    problem for a missing column, an empty file, a duplicated id or a missing
    or non-numeric coordinate.
    """
    try:
        table = pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True)
    except FileNotFoundError:
        raise InputError(path, "survey file not found") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputError(path, f"not a readable CSV ({exc})") from None
    missing = [c for c in SURVEY_COLUMNS if c not in table.columns]
    if missing:
        raise InputError(path, f"missing column(s) {', '.join(missing)}; expected header {','.join(SURVEY_COLUMNS)}")
    if table.empty:
        raise InputError(path, "no survey points")
    table = table[list(SURVEY_COLUMNS)].copy()
    for column in ("id", "code"):
        table[column] = table[column].str.strip()
    for i, row in table.iterrows():
        line = f"line {i + 2} (id {row['id']!r})"
        if not row["id"]:
            raise InputError(path, "empty point id", row=f"line {i + 2}")
        for axis in ("E", "N", "H"):
            value = row[axis].strip()
            if not value:
                raise InputError(path, f"missing {axis} coordinate", row=line)
            try:
                number = float(value)
            except ValueError:
                raise InputError(path, f"{axis} coordinate {value!r} is not a number", row=line) from None
            if not np.isfinite(number):
                raise InputError(path, f"{axis} coordinate {value!r} is not finite", row=line)
    duplicated = table["id"][table["id"].duplicated()]
    if len(duplicated):
        raise InputError(path, f"duplicated point id(s): {', '.join(sorted(set(duplicated)))}")
    for axis in ("E", "N", "H"):
        table[axis] = table[axis].astype(np.float64)
    return table


def write_survey(path: str | PathLike[str], table: pd.DataFrame) -> None:
    """Write a survey table with millimetre precision (a total station's resolution is 0.1 mm)."""
    table[list(SURVEY_COLUMNS)].to_csv(path, index=False, float_format="%.4f", lineterminator="\n")
