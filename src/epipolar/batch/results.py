"""The results file of a batch: one JSON line per pair, durable as soon as the pair finishes.

Each row is written with one ``write`` of a complete line, then flushed and fsync'd, so after a crash
or ``kill -9`` the file holds every finished row and at most one torn last line, which opening the
log cuts off. A rerun reads the keys already present and skips them: no pair is computed twice and no
key appears twice. Only one process appends at a time (an exclusive ``flock`` on the file).

Row layout (JSON, no NaN): ``pair`` ("name1 name2"), ``image1``, ``image2``, ``status`` ("ok" or
"error"), then for "ok" everything ``TwoViewResult.to_dict()`` gives (``verdict``, ``configuration``,
``diagnosis``, ``matches``, ``models``, ``pose``, ``timings``, ``inputs``), for "error" ``error``
(``type``, ``message``) and ``timings``.
"""

from __future__ import annotations

import fcntl
import json
import os
import tempfile
from pathlib import Path
from typing import Any

from epipolar.errors import InputError


class ResultsLog:
    """Append-only JSONL results of one batch; use as a context manager.

    Attributes:
        rows: the rows present when the log was opened plus those appended since, by pair key.
        truncated: bytes of a torn last line cut off on opening (0 when the file was clean).
    """

    def __init__(self, path: str | Path, retry_errors: bool = False) -> None:
        self.path = Path(path)
        self.retry_errors = retry_errors
        self.rows: dict[str, dict[str, Any]] = {}
        self.truncated = 0
        self._handle = None

    def __enter__(self) -> ResultsLog:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            handle = open(self.path, "a+b")  # noqa: SIM115 (kept open for the whole run)
        except OSError as exc:
            raise InputError(f"--output: cannot write {self.path}: {exc.strerror or exc}") from None
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            raise InputError(f"--output: {self.path} is being written by another batch run") from None
        self._handle = handle
        self._recover()
        return self

    def __exit__(self, *exc_info: object) -> None:
        if self._handle is not None:
            self._handle.close()
            self._handle = None

    def _recover(self) -> None:
        handle = self._handle
        handle.seek(0)
        data = handle.read()
        end = data.rfind(b"\n") + 1  # everything after the last newline is a torn write
        if end < len(data):
            self.truncated = len(data) - end
            handle.truncate(end)
            os.fsync(handle.fileno())
        for number, line in enumerate(data[:end].splitlines(), start=1):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
                key = row["pair"]
            except (ValueError, KeyError, TypeError):
                raise InputError(
                    f"--output: {self.path}:{number} is not a results row; "
                    "move the file away or pass another --output"
                ) from None
            self.rows[key] = row
        if self.retry_errors and any(row.get("status") == "error" for row in self.rows.values()):
            self.rows = {k: r for k, r in self.rows.items() if r.get("status") != "error"}
            self._rewrite()

    def _rewrite(self) -> None:
        """Replace the file by ``rows`` (drops error rows before a retry): a new file moved into place,
        so a kill during the rewrite leaves the old file or the new one, never a partial one."""
        fd, temp = tempfile.mkstemp(prefix=f".{self.path.name}-", suffix=".tmp", dir=self.path.parent)
        with os.fdopen(fd, "wb") as handle:
            handle.write(b"".join(_encode(row) for row in self.rows.values()))
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temp, self.path)
        replaced = open(self.path, "a+b")  # noqa: SIM115
        fcntl.flock(replaced.fileno(), fcntl.LOCK_EX)
        self._handle.close()
        self._handle = replaced

    def done(self, key: str) -> bool:
        return key in self.rows

    def append(self, row: dict[str, Any]) -> None:
        """Write one finished row durably; a key already present is refused."""
        key = row["pair"]
        if key in self.rows:
            raise ValueError(f"pair {key!r} is already in {self.path}")
        self._handle.write(_encode(row))
        self._handle.flush()
        os.fsync(self._handle.fileno())
        self.rows[key] = row


def _encode(row: dict[str, Any]) -> bytes:
    return (json.dumps(row, allow_nan=False, separators=(",", ":")) + "\n").encode("utf-8")


def read_rows(path: str | Path) -> list[dict[str, Any]]:
    """Every complete row of a results file, in file order (a torn last line is ignored)."""
    rows = []
    data = Path(path).read_bytes()
    for line in data[: data.rfind(b"\n") + 1].splitlines():
        if line.strip():
            rows.append(json.loads(line))
    return rows


def table_columns(rows: list[dict[str, Any]]) -> dict[str, list[Any]]:
    """Flatten rows into columns: fixed fields, one ``metric.<name>`` column per diagnosis metric (the
    union over rows, so metrics added to the diagnosis appear without a change here), and the
    diagnosis reasons as JSON text."""
    metric_names: dict[str, None] = {}
    for row in rows:
        metric_names.update(dict.fromkeys((row.get("diagnosis") or {}).get("metrics", {})))
    columns: dict[str, list[Any]] = {
        name: []
        for name in (
            "pair",
            "image1",
            "image2",
            "status",
            "verdict",
            "configuration",
            "error",
            "num_matches",
            "seconds",
            "reasons",
        )
    }
    columns.update({f"metric.{name}": [] for name in metric_names})
    for row in rows:
        diagnosis = row.get("diagnosis") or {}
        metrics = diagnosis.get("metrics", {})
        error = row.get("error")
        columns["pair"].append(row["pair"])
        columns["image1"].append(row.get("image1"))
        columns["image2"].append(row.get("image2"))
        columns["status"].append(row.get("status"))
        columns["verdict"].append(row.get("verdict"))
        columns["configuration"].append(row.get("configuration"))
        columns["error"].append(None if error is None else f"{error['type']}: {error['message']}")
        columns["num_matches"].append((row.get("matches") or {}).get("num_matches"))
        columns["seconds"].append((row.get("timings") or {}).get("total"))
        columns["reasons"].append(json.dumps(diagnosis["reasons"]) if "reasons" in diagnosis else None)
        for name in metric_names:
            columns[f"metric.{name}"].append(metrics.get(name))
    return columns


def export_parquet(rows: list[dict[str, Any]], path: str | Path) -> Path:
    """Write the rows as a Parquet table (see ``table_columns``); returns the path."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    columns = table_columns(rows)
    types = {"num_matches": pa.int64(), "seconds": pa.float64()}
    arrays = {}
    for name, values in columns.items():
        if name.startswith("metric."):
            if all(v is None or isinstance(v, (int, float)) for v in values):
                values, kind = [None if v is None else float(v) for v in values], pa.float64()
            else:  # a non-numeric metric: keep it readable as JSON text
                values, kind = [None if v is None else json.dumps(v) for v in values], pa.string()
        else:
            kind = types.get(name, pa.string())
        arrays[name] = pa.array(values, type=kind)
    target = Path(path)
    try:
        pq.write_table(pa.table(arrays), target)
    except OSError as exc:
        raise InputError(f"--parquet: cannot write {target}: {exc}") from None
    return target
