"""trace.arrows: the controller-rate trace as an Arrow IPC stream (``--trace-format arrow``).

An IPC *stream* (not the Arrow file format, not Parquet) because it has no footer: every
record batch is complete on disk once written and flushed, so a killed run keeps every batch
up to the kill, like trace.csv keeps its rows; a batch cut mid-write is dropped on reading.
Columns are float64, named as trace.csv's header; pandas, polars, DuckDB and R's arrow read it
directly (``pyarrow.ipc.open_stream``). pyarrow is imported only when the format is used.
"""
from __future__ import annotations

from pathlib import Path
from typing import Iterable

import numpy as np

ARROW_TRACE = "trace.arrows"
CSV_TRACE = "trace.csv"
TRACE_FORMATS = ("csv", "arrow")


def trace_file(fmt: str) -> str:
    """File name of the trace for a --trace-format value."""
    return ARROW_TRACE if fmt == "arrow" else CSV_TRACE


class ArrowStream:
    """Arrow IPC stream written one record batch per call and flushed (a kill keeps the batches)."""

    def __init__(self, path: Path, columns: Iterable[str]):
        import pyarrow as pa

        self.path = path
        self.columns = list(columns)
        self._pa = pa
        self._schema = pa.schema([(c, pa.float64()) for c in self.columns])
        self._fh = open(path, "wb")
        self._writer = pa.ipc.new_stream(self._fh, self._schema)
        self._fh.flush()

    def write_array(self, rows: np.ndarray) -> None:
        if len(rows):
            pa = self._pa
            arrays = [pa.array(np.ascontiguousarray(rows[:, j], dtype=float)) for j in range(len(self.columns))]
            self._writer.write_batch(pa.RecordBatch.from_arrays(arrays, schema=self._schema))
            self._fh.flush()

    def close(self) -> None:
        if not self._fh.closed:
            self._writer.close()
            self._fh.close()


def read_arrow_trace(path: Path) -> tuple[dict[str, np.ndarray], int, bool]:
    """(columns, n_rows, truncated) of a trace.arrows; a batch cut by a kill is dropped (truncated).

    Raises ValueError when the file is not an Arrow IPC stream at all.
    """
    import pyarrow as pa

    batches = []
    truncated = False
    with open(path, "rb") as fh:
        try:
            reader = pa.ipc.open_stream(fh)
        except (pa.ArrowInvalid, OSError) as exc:
            raise ValueError(f"not an Arrow IPC stream ({exc})") from None
        names = reader.schema.names
        while True:
            try:
                batches.append(reader.read_next_batch())
            except StopIteration:
                break
            except (pa.ArrowInvalid, OSError):
                truncated = True  # the writer was killed mid-batch
                break
    cols = {}
    for j, name in enumerate(names):
        parts = [b.column(j).to_numpy(zero_copy_only=False) for b in batches]
        cols[name] = np.ascontiguousarray(np.concatenate(parts).astype(float)) if parts else np.empty(0)
    n = sum(b.num_rows for b in batches)
    return cols, n, truncated
