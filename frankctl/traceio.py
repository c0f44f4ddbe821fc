"""trace.arrows: the controller-rate trace as an Arrow IPC stream (``--trace-format arrow``).

An IPC *stream* (not the Arrow file format, not Parquet) because it has no footer: every
record batch is complete on disk once written, so a killed run keeps every batch up to the
kill (batches are written at least every 0.5 s of wall time, see ArrowStream); a batch cut
mid-write is dropped on reading.
Columns are float64, named as trace.csv's header; pandas, polars, DuckDB and R's arrow read it
directly (``pyarrow.ipc.open_stream``). pyarrow is imported only when the format is used.
"""
from __future__ import annotations

import os

import time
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
    """Arrow IPC stream of record batches; a kill keeps every batch written before it.

    Rows are gathered into batches of up to ``max_rows`` and written when the batch is full or
    ``max_wait_s`` of wall time has passed since the last write (and at close): a record batch
    has a fixed cost of about 0.2 ms, so one per control phase would cost more than the rows,
    while a kill loses at most the last ``max_wait_s`` seconds of wall time. Each batch goes
    to the OS as it is written (Arrow's unbuffered OSFile).
    """

    def __init__(self, path: Path, columns: Iterable[str], max_rows: int = 16384, max_wait_s: float = 0.5):
        import pyarrow as pa

        self.path = path
        self.columns = list(columns)
        self.max_rows, self.max_wait_s = max_rows, max_wait_s
        self._pa = pa
        self._schema = pa.schema([(c, pa.float64()) for c in self.columns])
        from frankctl.runs.writers import open_new_fd

        # created new and not through a link (frankctl.runs.writers.open_new_fd); Arrow then opens the
        # file it finds there, in a directory only this user can write (runs.claim_dir)
        os.close(open_new_fd(path))
        self._fh = pa.OSFile(str(path), "wb")
        self._writer = pa.ipc.new_stream(self._fh, self._schema)
        # the batch being gathered, column-major: each column goes to Arrow without a copy
        self._cols = np.empty((len(self.columns), max_rows))
        self._bufs = [pa.py_buffer(c) for c in self._cols]
        self._n_pending = 0
        self._last = time.monotonic()

    def write_array(self, rows: np.ndarray) -> None:
        rows = np.asarray(rows, dtype=float)
        done = 0
        while done < len(rows):
            m = min(len(rows) - done, self.max_rows - self._n_pending)
            self._cols[:, self._n_pending:self._n_pending + m] = rows[done:done + m].T
            self._n_pending += m
            done += m
            if self._n_pending == self.max_rows:
                self.flush()
        if time.monotonic() - self._last >= self.max_wait_s:
            self.flush()

    def flush(self) -> None:
        if self._n_pending:
            pa, n = self._pa, self._n_pending
            arrays = [pa.Array.from_buffers(pa.float64(), n, [None, b]) for b in self._bufs]
            # written through before it returns (OSFile is unbuffered), so the columns are free again
            self._writer.write_batch(pa.RecordBatch.from_arrays(arrays, schema=self._schema))
            self._n_pending = 0
        self._last = time.monotonic()

    def close(self) -> None:
        if not self._fh.closed:
            self.flush()
            self._writer.close()
            self._fh.close()


def read_arrow_trace(path: Path) -> tuple[dict[str, np.ndarray], int, bool]:
    """(columns, n_rows, truncated) of a trace.arrows; a batch cut by a kill is dropped (truncated).

    Raises ValueError when the file is not an Arrow IPC stream at all.
    """
    import pyarrow as pa

    batches = []
    truncated = False
    if Path(path).stat().st_size == 0:
        return {}, 0, True  # killed before its first batch (the schema goes out with it)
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
