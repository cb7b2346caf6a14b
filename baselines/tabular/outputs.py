"""What every tabular command writes the same way: CSV files, intervals as text, the seeds
of a call, and the report's provenance section.

CSV cells: floats as ``repr`` (which round-trips the double exactly), ``None`` and absent
columns as empty cells. A report's last section (:func:`section_provenance`) says how many
runs it rests on and their own compute time, which calls trained them, the commits and
package versions they were made with, and where every run's spec and result is saved.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

from baselines.tabular.stats import Interval

__all__ = ["csv_cell", "fmt", "section_provenance", "seed_text", "write_csv", "write_rows_csv"]


def csv_cell(value: Any) -> Any:
    """Floats as ``repr`` (which round-trips the double exactly), ``None`` as an empty cell."""
    if value is None:
        return ""
    return repr(value) if isinstance(value, float) else value


def write_csv(path: Path, header: Sequence[str], rows: Iterable[Sequence[Any] | Mapping[str, Any]]) -> Path:
    """``header``, then one line per row: a sequence in the header's order, or a mapping by
    column name (an absent column is an empty cell; a column not in the header is an error)."""
    lines = []
    for row in rows:
        if isinstance(row, Mapping):
            unknown = set(row) - set(header)
            if unknown:
                raise ValueError(f"{path}: columns {sorted(unknown)} are not in the header")
            lines.append([csv_cell(row.get(c)) for c in header])
        else:
            lines.append([csv_cell(v) for v in row])
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        writer.writerows(lines)
    return path


def write_rows_csv(path: Path, rows: Sequence[NamedTuple]) -> Path:
    """One line per named row, the field names as the header."""
    if not rows:
        raise ValueError(f"{path}: no rows to write")
    fields = rows[0]._fields
    return write_csv(path, fields, [[getattr(row, f) for f in fields] for row in rows])


def fmt(iv: Interval, digits: int = 2) -> str:
    """``mean [lo, hi]`` with ``digits`` decimals."""
    return f"{iv.mean:.{digits}f} [{iv.lo:.{digits}f}, {iv.hi:.{digits}f}]"


def seed_text(seeds: Sequence[int]) -> str:
    """``0..9`` for a range of seeds, else the list."""
    if list(seeds) == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}..{seeds[-1]}"
    return ", ".join(map(str, seeds))


def section_provenance(
    n_runs: int,
    compute_s: float,
    calls: Sequence[str],
    metas: Sequence[Mapping[str, Any]],
    saved: Sequence[str],
) -> list[str]:
    """The ``## Provenance`` section: ``n_runs`` runs and their own ``compute_s`` seconds, one
    line per call of ``calls``, the commits and versions of ``metas`` (each run's saved
    provenance) and the lines of ``saved`` (where the scenarios and runs are)."""
    commits = sorted({str(m.get("git_commit", "unknown")) for m in metas})
    versions = sorted({json.dumps(m.get("versions", {}), sort_keys=True) for m in metas})
    return [
        "## Provenance",
        "",
        f"- runs: {n_runs}, their own compute time summed: {compute_s:.1f} s",
        *(f"- {c}" for c in calls),
        f"- git commit(s) of the runs: {', '.join(commits)}",
        *(f"- versions: {v}" for v in versions),
        *(f"- {s}" for s in saved),
        "",
    ]
