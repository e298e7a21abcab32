"""The run's record: a Parquet table beside the outputs, one row per mesh rigged or failed.

While a run goes, the driver flushes finished rows as parts (``DEST/_volskel/part-*.parquet``,
each written whole); at the end the parts and any earlier table are merged into
``DEST/results.parquet`` (the latest row per id) and the parts removed. A run killed at any point
leaves its finished rows in one or the other, so a restart knows what is complete.

Columns: id, source, outputs (the files written, relative to DEST), joints, status ("ok",
"failed"), error (one line, empty when ok), seconds (total), seconds_load, seconds_features,
seconds_network, seconds_extraction, seconds_skinning, seconds_write, attempt, finished (UTC
epoch seconds).
"""

from __future__ import annotations

import time
import uuid
from dataclasses import asdict, dataclass, field

RESULTS = "results.parquet"
PARTS = "_volskel"
STAGES = ("load", "features", "network", "extraction", "skinning", "write")


@dataclass
class Record:
    id: str
    source: str
    status: str
    outputs: list[str] = field(default_factory=list)
    joints: int = 0
    error: str = ""
    seconds: float = 0.0
    stages: dict = field(default_factory=dict)
    attempt: int = 1
    finished: float = field(default_factory=time.time)

    def row(self) -> dict:
        out = asdict(self)
        stages = out.pop("stages")
        out.update({f"seconds_{s}": float(stages.get(s, 0.0)) for s in STAGES})
        return out


def _schema():
    import pyarrow as pa

    return pa.schema([("id", pa.string()), ("source", pa.string()), ("status", pa.string()),
                      ("outputs", pa.list_(pa.string())), ("joints", pa.int32()), ("error", pa.string()),
                      ("seconds", pa.float64())] + [(f"seconds_{s}", pa.float64()) for s in STAGES]
                     + [("attempt", pa.int32()), ("finished", pa.float64())])


def _table(rows: list[dict]):
    import pyarrow as pa

    schema = _schema()
    return pa.Table.from_pylist([{k: r.get(k) for k in schema.names} for r in rows], schema=schema)


def _write(fs, path: str, rows: list[dict]) -> None:
    """A Parquet file written whole: to a temporary name beside it, then moved (a local rename; on
    object storage one PUT, which no reader sees half-done)."""
    import pyarrow.parquet as pq

    tmp = f"{path}.{uuid.uuid4().hex}.tmp"
    with fs.open(tmp, "wb") as fh:
        pq.write_table(_table(rows), fh)
    fs.mv(tmp, path)


def write_part(fs, dest: str, records: list[Record]) -> None:
    """Flush finished rows as a new part of the record."""
    if records:
        fs.makedirs(f"{dest}/{PARTS}", exist_ok=True)
        _write(fs, f"{dest}/{PARTS}/part-{time.time_ns()}-{uuid.uuid4().hex[:8]}.parquet", [r.row() for r in records])


def read_rows(fs, dest: str) -> dict[str, dict]:
    """{id: its latest row} from the table and every part under ``dest``."""
    import pyarrow.parquet as pq

    paths = [f"{dest}/{RESULTS}"] if fs.isfile(f"{dest}/{RESULTS}") else []
    if fs.isdir(f"{dest}/{PARTS}"):
        paths += sorted(p for p in fs.ls(f"{dest}/{PARTS}", detail=False) if p.endswith(".parquet"))
    latest: dict[str, dict] = {}
    for p in paths:
        with fs.open(p, "rb") as fh:
            for row in pq.read_table(fh).to_pylist():
                if row["id"] not in latest or row["finished"] >= latest[row["id"]]["finished"]:
                    latest[row["id"]] = row
    return latest


def consolidate(fs, dest: str) -> dict[str, dict]:
    """Merge the parts into ``DEST/results.parquet`` (rows sorted by id) and remove them."""
    rows = read_rows(fs, dest)
    _write(fs, f"{dest}/{RESULTS}", [rows[k] for k in sorted(rows)])
    if fs.isdir(f"{dest}/{PARTS}"):
        fs.rm(f"{dest}/{PARTS}", recursive=True)
    return rows
