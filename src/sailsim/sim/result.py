"""Simulation results as values: columns by name, a success flag and a message."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..io import write_columns
from .diagnostics import diagnostics

__all__ = ["Result", "trajectory_columns"]


def trajectory_columns(model, t, states, angles, outputs: dict, wind, current) -> dict[str, np.ndarray]:
    """A trajectory's columns, in file order: ``t`` ``(n_rows,)``, the model's ``states`` ``(n_rows, n)``,
    ``delta_s, delta_r`` (``angles`` ``(n_rows, 2)``), the diagnostics (:func:`diagnostics` in ``wind``,
    ``current`` at the rows' times: ``(n_rows, 3)`` or ``(3,)``, m/s), then the controller's ``outputs``
    (name -> ``(n_rows,)``).  Every engine writes its rows through this one function."""
    columns = {"t": np.asarray(t, dtype=float)}
    columns.update((name, states[:, k]) for k, name in enumerate(model.state_names))
    columns["delta_s"], columns["delta_r"] = angles[:, 0], angles[:, 1]
    columns.update(diagnostics(model, states, wind, current))
    columns.update((name, np.asarray(values, dtype=float)) for name, values in outputs.items())
    return columns


@dataclass(frozen=True)
class Result:
    """A trajectory: one row per output time.

    ``columns`` maps each column name (``t``, the model's states, ``delta_s``, ``delta_r``,
    diagnostics, controller outputs) to an array ``(n_rows,)`` in SI units and radians.
    ``success`` is False when the solver failed; the rows computed before the failure are kept.
    """

    columns: dict[str, np.ndarray]
    success: bool = True
    message: str = "ok"
    scenario: object = field(default=None, compare=False, repr=False)
    # why a run ended early: a physical end, "capsized" or "driven astern"; "budget"; "stiff" or "rough"
    # (sailsim.sim.watch); "command" (a controller's non-finite command); "" (finished, or a solver failure)
    event: str = ""

    @property
    def t(self) -> np.ndarray:
        """Output times (s)."""
        return self.columns["t"]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __len__(self) -> int:
        return len(self.columns["t"])

    @property
    def names(self) -> list[str]:
        """Column names, in file order."""
        return list(self.columns)

    def to_csv(self, path) -> Path:
        """Write the trajectory CSV (a header row of column names, then one row per output time)."""
        return write_columns(path, self.columns)

    def to_dataframe(self):
        """The trajectory as a pandas DataFrame (needs pandas: ``pip install 'sailsim[pandas]'``)."""
        try:
            import pandas as pd
        except ImportError as error:  # pragma: no cover - depends on the environment
            raise ImportError("to_dataframe() needs pandas: pip install 'sailsim[pandas]'") from error
        return pd.DataFrame({name: values for name, values in self.columns.items()})
