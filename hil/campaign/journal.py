"""Results as runs finish: one JSON line per run appended to journal.jsonl and flushed to the
kernel at once (write + flush, no fsync), so a SIGKILL of the campaign loses at most the line
being written (a torn last line is dropped on reading): what a killed process wrote is in the
page cache. fsync is for power loss or an OS crash only: at most every FSYNC_S and at close()
(an fsync per row costs ~3 ms here, 5 % of a 20 s inproc run), so such a crash loses at most the
last FSYNC_S of rows, and --resume runs those again.
A Parquet file cannot be appended and is unreadable after a kill; compact() rewrites
results.parquet from parquet + journal atomically (temp file + rename), then empties the journal.
A case id appears in the results at most once: the first row written for it wins.
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

JOURNAL = "journal.jsonl"
RESULTS = "results.parquet"
FSYNC_S = 5.0


def _clean(row: dict) -> dict:
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in row.items()}


class Journal:
    def __init__(self, out_dir: Path):
        self.dir = Path(out_dir)
        self.path = self.dir / JOURNAL
        self.dir.mkdir(parents=True, exist_ok=True)
        self._drop_torn_tail()
        self._f = open(self.path, "a", encoding="utf-8")
        self._synced = time.monotonic()

    def _drop_torn_tail(self) -> None:
        """A kill mid-write leaves a last line without its newline: cut it off before appending."""
        if not self.path.exists():
            return
        data = self.path.read_bytes()
        if data and not data.endswith(b"\n"):
            cut = data.rfind(b"\n") + 1
            with open(self.path, "r+b") as f:
                f.truncate(cut)

    def append(self, row: dict) -> None:
        self._f.write(json.dumps(_clean(row), separators=(",", ":")) + "\n")
        self._f.flush()
        if time.monotonic() - self._synced >= FSYNC_S:
            os.fsync(self._f.fileno())
            self._synced = time.monotonic()

    def close(self) -> None:
        self._f.flush()
        os.fsync(self._f.fileno())
        self._f.close()


def read_journal(out_dir: Path) -> list[dict]:
    path = Path(out_dir) / JOURNAL
    if not path.exists():
        return []
    rows = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            continue  # only a torn last line can be partial (append + fsync per line)
    return rows


def read_results(out_dir: Path) -> list[dict]:
    """Rows of results.parquet then the journal, first row per case id kept."""
    rows: list[dict] = []
    pq_path = Path(out_dir) / RESULTS
    if pq_path.exists():
        import pyarrow.parquet as pq

        rows = pq.read_table(pq_path).to_pylist()
    rows += read_journal(out_dir)
    seen: set[str] = set()
    out = []
    for r in rows:
        if r["case_id"] not in seen:
            seen.add(r["case_id"])
            out.append(r)
    return out


def write_parquet(rows: list[dict], path: Path) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    cols = {k: [r.get(k) for r in rows] for k in keys}
    table = pa.table(cols) if rows else pa.table({"case_id": pa.array([], pa.string())})
    tmp = path.with_name(f".{path.name}.tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)


def compact(out_dir: Path, order: list[str] | None = None) -> list[dict]:
    """results.parquet := parquet + journal (ordered as the campaign's cases); journal emptied."""
    out_dir = Path(out_dir)
    rows = read_results(out_dir)
    if order is not None:
        pos = {cid: i for i, cid in enumerate(order)}
        rows.sort(key=lambda r: pos.get(r["case_id"], len(pos)))
    write_parquet(rows, out_dir / RESULTS)
    j = out_dir / JOURNAL
    if j.exists():
        j.unlink()
    return rows
