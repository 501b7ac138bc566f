"""Gain tables: one full design per point of an encounter grid (issue 3, sections 3-4).

- :mod:`~designer.sweeps.tables.rows` -- a design flattened into a row, angles relative to
  the line of sight;
- :mod:`~designer.sweeps.tables.journal` -- the journal that ``--resume`` continues from,
  and the progress line;
- :mod:`~designer.sweeps.tables.build` -- the build over local processes or Dask;
- :mod:`~designer.sweeps.tables.writers` -- CSV/JSON/Parquet and the metadata sidecar;
- :mod:`~designer.sweeps.tables.gaintable` -- :class:`GainTable`, reading and interpolating.

The grid file itself is :mod:`designer.inputs.grid`.
"""

from designer.sweeps.tables.build import CHUNK, build_table
from designer.sweeps.tables.gaintable import GainTable
from designer.sweeps.tables.journal import journal_path
from designer.sweeps.tables.rows import COLUMNS
from designer.sweeps.tables.writers import FORMATS, write_table

__all__ = ["CHUNK", "COLUMNS", "FORMATS", "GainTable", "build_table", "journal_path",
           "write_table"]
