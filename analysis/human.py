"""Loader for the HapticMaster trial CSV files of the Bazzi et al. cup-and-ball experiment.

File layout (see analysis/data/*/SOURCE.md): ``Key,value,unit`` metadata lines (some
irregular: two fields, a unit containing a comma), a column-name line starting with ``Time``,
a units line, then data rows at ~91-95 Hz with jittered steps; CRLF line endings. Columns are
selected by name, so full (11-column) and trimmed (5-column) files both load.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

DATA_DIR = Path(__file__).with_name("data")
REQUIRED_COLUMNS = ("Time", "Cart_Pos_X", "Cart_Vel_X", "Pendulum_Angle", "Pendulum_AngularVel")


class HumanDataError(ValueError):
    """A trial file that cannot be used; the message names the file and the problem."""


@dataclass(frozen=True)
class HumanTrial:
    """One trial as recorded (time from the file's first sample, s; SI units)."""

    path: Path
    metadata: dict[str, str]
    t_s: np.ndarray
    columns: dict[str, np.ndarray]

    def number(self, key: str) -> float:
        """A numeric metadata value, e.g. ``number("targetTime")``."""
        try:
            return float(self.metadata[key])
        except (KeyError, ValueError) as exc:
            raise HumanDataError(f"{self.path}: metadata {key!r} missing or not a number") from exc


def load_trial(path: str | Path) -> HumanTrial:
    """Read one trial file; raises HumanDataError naming the file and the problem."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8", errors="strict").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise HumanDataError(f"{path}: cannot read: {exc}") from exc
    header = next((i for i, line in enumerate(lines) if line.startswith("Time,")), None)
    if header is None:
        raise HumanDataError(f"{path}: no column-name line starting with 'Time,' (empty or not a trial file)")
    metadata = {}
    for line in lines[:header]:
        key, _, rest = line.partition(",")
        metadata[key.strip()] = rest.split(",", 1)[0].strip()
    names = [n.strip() for n in lines[header].split(",")]
    missing = [c for c in REQUIRED_COLUMNS if c not in names]
    if missing:
        raise HumanDataError(f"{path}: missing columns {missing} (has {names})")
    rows = [line.split(",") for line in lines[header + 2:] if line.strip()]
    if not rows:
        raise HumanDataError(f"{path}: no data rows")
    bad = next((i for i, r in enumerate(rows) if len(r) != len(names)), None)
    if bad is not None:
        raise HumanDataError(f"{path}: data row {bad + 1} has {len(rows[bad])} fields, expected "
                             f"{len(names)} (truncated file?)")
    try:
        data = np.array(rows, dtype=float)
    except ValueError as exc:
        raise HumanDataError(f"{path}: a data value is not a number: {exc}") from exc
    if not np.all(np.isfinite(data)):
        r, c = np.argwhere(~np.isfinite(data))[0]
        raise HumanDataError(f"{path}: NaN or inf in column {names[c]!r}, data row {r + 1}")
    t = data[:, names.index("Time")]
    if np.any(np.diff(t) <= 0):
        i = int(np.argmax(np.diff(t) <= 0))
        raise HumanDataError(f"{path}: Time is not increasing at data row {i + 2} ({t[i]} -> {t[i + 1]})")
    cols = {n: data[:, j] for j, n in enumerate(names)}
    return HumanTrial(path, metadata, t - t[0], cols)


def bundled_trials(block: int) -> list[Path]:
    """The bundled sample trials of participant S1 in block 3 or 4."""
    return sorted((DATA_DIR / f"S1_B{block}").glob("*.csv"))
