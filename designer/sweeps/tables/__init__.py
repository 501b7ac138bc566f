"""Gain tables: one full design per point of an encounter grid (issue 3, sections 3-4).

- :mod:`~designer.sweeps.tables.rows` -- a design flattened into a row, angles relative to
  the line of sight;
- :mod:`~designer.sweeps.tables.journal` -- the journal that ``--resume`` continues from,
  and the progress line;
- :mod:`~designer.sweeps.tables.chunks` -- a chunk of rows designed in one process (what
  every worker runs);
- :mod:`~designer.sweeps.tables.build` -- the build over local processes or Dask;
- :mod:`~designer.sweeps.tables.writers` -- CSV/JSON/Parquet and the metadata sidecar;
- :mod:`~designer.sweeps.tables.gaintable` -- :class:`GainTable`, reading and interpolating.

The grid file itself is :mod:`designer.inputs.grid`; the workers ``designer table`` starts
before its imports are :mod:`~designer.sweeps.tables.prestart`.
"""

from designer import lazy

#: Public name -> module (loaded on first use, PEP 562: the command line's
#: :mod:`~designer.sweeps.tables.prestart` imports no NumPy).
_PUBLIC = {
    "CHUNK": "designer.sweeps.tables.chunks",
    "build_table": "designer.sweeps.tables.build",
    "GainTable": "designer.sweeps.tables.gaintable",
    "journal_path": "designer.sweeps.tables.journal",
    "COLUMNS": "designer.sweeps.tables.rows",
    "FORMATS": "designer.sweeps.tables.writers",
    "write_table": "designer.sweeps.tables.writers",
}

__all__ = sorted(_PUBLIC)


__getattr__, __dir__ = lazy.names(__name__, _PUBLIC)
