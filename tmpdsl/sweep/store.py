"""Where a sweep's records go: JSON lines, a JSON array, CSV or Parquet, chosen by suffix.

Every store keeps what it has on disk at every moment, so a killed sweep loses at most the
points that were running: JSON lines and CSV append one line per finished point (flushed);
a JSON array and a Parquet file are rewritten whole through a temporary file and a rename.
`load` reads what an earlier run left (dropping a line torn by a kill) for `--resume`, and
`finish` rewrites the file in the sweep's point order, so two runs of one sweep leave the
same file but for the timing fields.
"""

from __future__ import annotations

import csv
import io
import json
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import IO, Any, Protocol

from tmpdsl.sweep.params import SweepUsageError
from tmpdsl.sweep.point import FIELDS

Record = dict[str, object]
PARAM_PREFIX = "param."  # CSV and Parquet columns of the swept values: param.N, param.safe
_INT_FIELDS = frozenset({"states", "controller_bytes", "memory_modes"})
_FLOAT_FIELDS = frozenset({"check_s", "graph_s", "lower_s", "synth_s", "emit_s", "total_s",
                           "graph_build_s", "peak_rss_mib", "timeout"})
SUFFIXES = (".jsonl", ".ndjson", ".json", ".csv", ".parquet")


class Store(Protocol):
    def load(self) -> list[Record]: ...
    def begin(self, records: list[Record]) -> None: ...
    def add(self, record: Record) -> None: ...
    def finish(self, records: list[Record]) -> None: ...


def replace_atomically(path: Path, data: bytes) -> None:
    """Write through `tmpdsl.outputs` (synced temporary file and rename; regular files
    only, symlinks written through): readers see the old file or the new one, never a part.
    Raises `OutputError` (an OSError) on refusal or failure."""
    from tmpdsl.outputs import write_output

    path.parent.mkdir(parents=True, exist_ok=True)
    write_output(path, data, allow_stdout=False)


def _ordered(record: Record) -> Record:
    """A record's keys in `FIELDS` order (extra keys of custom tasks after them)."""
    out = {k: record.get(k) for k in FIELDS}
    out.update((k, v) for k, v in record.items() if k not in out)
    return out


# ---------------------------------------------------------------- JSON


class JsonLinesStore:
    """One record per line; `path` None streams to stdout (nothing to load or rewrite)."""

    def __init__(self, path: Path | None):
        self.path = path
        self._file: IO[str] | None = None

    def load(self) -> list[Record]:
        if self.path is None or not self.path.exists():
            return []
        records = []
        for line in self.path.read_text(encoding="utf-8").splitlines():
            try:
                record = json.loads(line)
            except json.JSONDecodeError:
                continue  # the last line of a killed run, cut mid-write
            if isinstance(record, dict) and isinstance(record.get("point"), str):
                records.append(record)
        return records

    @staticmethod
    def _text(records: Iterable[Record]) -> str:
        return "".join(json.dumps(_ordered(r)) + "\n" for r in records)

    def begin(self, records: list[Record]) -> None:
        if self.path is None:
            self._file = sys.stdout
            return
        replace_atomically(self.path, self._text(records).encode("utf-8"))
        self._file = self.path.open("a", encoding="utf-8")

    def add(self, record: Record) -> None:
        assert self._file is not None
        self._file.write(json.dumps(_ordered(record)) + "\n")
        self._file.flush()

    def finish(self, records: list[Record]) -> None:
        if self._file is not None and self._file is not sys.stdout:
            self._file.close()
        self._file = None
        if self.path is not None:
            replace_atomically(self.path, self._text(records).encode("utf-8"))


class _RewrittenStore:
    """A store whose file is rewritten whole after every point (`_write` says how)."""

    records: list[Record]

    def _write(self, records: list[Record]) -> None:
        raise NotImplementedError

    def begin(self, records: list[Record]) -> None:
        self.records = list(records)
        self._write(self.records)

    def add(self, record: Record) -> None:
        self.records.append(record)
        self._write(self.records)

    def finish(self, records: list[Record]) -> None:
        self._write(records)


class JsonArrayStore(_RewrittenStore):
    """A JSON array of records, rewritten whole after every point."""

    def __init__(self, path: Path):
        self.path = path
        self.records: list[Record] = []

    def load(self) -> list[Record]:
        if not self.path.exists():
            return []
        try:
            data = json.loads(self.path.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise SweepUsageError(f"{self.path}: not a JSON array of sweep results") from None
        if not isinstance(data, list) or not all(isinstance(r, dict) for r in data):
            raise SweepUsageError(f"{self.path}: not a JSON array of sweep results")
        return data

    def _write(self, records: list[Record]) -> None:
        text = json.dumps([_ordered(r) for r in records], indent=1) + "\n"
        replace_atomically(self.path, text.encode("utf-8"))



# ---------------------------------------------------------------- tables (CSV, Parquet)


def flat_row(record: Record, param_names: list[str]) -> dict[str, object]:
    params = record.get("params") or {}
    assert isinstance(params, dict)
    row: dict[str, object] = {"point": record.get("point")}
    row.update((PARAM_PREFIX + n, params.get(n)) for n in param_names)
    row.update((k, v) for k, v in _ordered(record).items() if k not in ("point", "params"))
    return row


def unflatten(row: dict[str, object]) -> Record:
    """A table row back to a record, typed as the JSON stores keep it."""
    record: Record = {"point": row.get("point"),
                      "params": {k[len(PARAM_PREFIX):]: str(v) for k, v in row.items()
                                 if k.startswith(PARAM_PREFIX) and v not in (None, "")}}
    for key, value in row.items():
        if key == "point" or key.startswith(PARAM_PREFIX):
            continue
        if value in (None, ""):
            record[key] = None
        elif key in _INT_FIELDS:
            record[key] = int(str(value))
        elif key in _FLOAT_FIELDS:
            record[key] = float(str(value))
        else:
            record[key] = value
    return _ordered(record)


def _param_names(records: Iterable[Record]) -> list[str]:
    names: dict[str, None] = {}
    for r in records:
        params = r.get("params") or {}
        assert isinstance(params, dict)
        names.update(dict.fromkeys(params))
    return list(names)


class CsvStore:
    """One row per record; columns `point`, `param.NAME` per parameter, then `FIELDS`."""

    def __init__(self, path: Path, param_names: list[str]):
        self.path = path
        self.param_names = param_names
        self._file: IO[str] | None = None
        self._writer: csv.DictWriter[str] | None = None

    def load(self) -> list[Record]:
        if not self.path.exists():
            return []
        text = self.path.read_text(encoding="utf-8")
        reader = csv.reader(io.StringIO(text))
        rows = list(reader)
        if not rows:
            return []
        header = rows[0]
        complete_text = text.endswith("\n")
        records = []
        for i, values in enumerate(rows[1:], start=1):
            last = i == len(rows) - 1
            if len(values) != len(header) or (last and not complete_text):
                continue  # a row cut by a kill
            records.append(unflatten(dict(zip(header, values))))
        return records

    def _columns(self, records: list[Record]) -> list[str]:
        names = list(dict.fromkeys(self.param_names + _param_names(records)))
        self.param_names = names
        extra = list(dict.fromkeys(k for r in records for k in r if k not in FIELDS))
        return (["point"] + [PARAM_PREFIX + n for n in names]
                + [f for f in FIELDS if f not in ("point", "params")] + extra)

    def _text(self, records: list[Record], columns: list[str]) -> str:
        out = io.StringIO()
        writer = csv.DictWriter(out, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
        writer.writeheader()
        for r in records:
            writer.writerow(flat_row(r, self.param_names))
        return out.getvalue()

    def begin(self, records: list[Record]) -> None:
        columns = self._columns(records)
        replace_atomically(self.path, self._text(records, columns).encode("utf-8"))
        self._file = self.path.open("a", encoding="utf-8", newline="")
        self._writer = csv.DictWriter(self._file, fieldnames=columns, extrasaction="ignore",
                                      lineterminator="\n")

    def add(self, record: Record) -> None:
        assert self._writer is not None and self._file is not None
        self._writer.writerow(flat_row(record, self.param_names))
        self._file.flush()

    def finish(self, records: list[Record]) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
        replace_atomically(self.path, self._text(records, self._columns(records)).encode("utf-8"))


def _pyarrow() -> Any:  # pyarrow ships no type information
    try:
        import pyarrow
        import pyarrow.parquet
    except ImportError:
        raise SweepUsageError("writing .parquet needs pyarrow: pip install 'tmpc[parquet]' "
                              "(or choose -o results.jsonl, .json or .csv)") from None
    return pyarrow


class ParquetStore(_RewrittenStore):
    """A Parquet table (the CSV's columns, typed), rewritten whole after every point."""

    def __init__(self, path: Path, param_names: list[str]):
        self.pa = _pyarrow()
        self.path = path
        self.param_names = param_names
        self.records: list[Record] = []

    def load(self) -> list[Record]:
        if not self.path.exists():
            return []
        try:
            rows = self.pa.parquet.read_table(self.path).to_pylist()
        except (OSError, self.pa.ArrowException) as e:
            raise SweepUsageError(f"{self.path}: not a readable Parquet file: {e}") from None
        return [unflatten(row) for row in rows]

    def _write(self, records: list[Record]) -> None:
        pa = self.pa
        self.param_names = list(dict.fromkeys(self.param_names + _param_names(records)))
        fields = [pa.field("point", pa.string())]
        fields += [pa.field(PARAM_PREFIX + n, pa.string()) for n in self.param_names]
        for f in FIELDS:
            if f in ("point", "params"):
                continue
            kind = (pa.int64() if f in _INT_FIELDS else pa.float64() if f in _FLOAT_FIELDS
                    else pa.string())
            fields.append(pa.field(f, kind))
        schema = pa.schema(fields)
        rows = [{k: v for k, v in flat_row(r, self.param_names).items() if k in schema.names}
                for r in records]
        sink = pa.BufferOutputStream()
        pa.parquet.write_table(pa.Table.from_pylist(rows, schema=schema), sink)
        replace_atomically(self.path, sink.getvalue().to_pybytes())



class MemoryStore:
    """Keeps the records in memory only (for Python callers that want just the result)."""

    def __init__(self) -> None:
        self.records: list[Record] = []

    def load(self) -> list[Record]:
        return list(self.records)

    def begin(self, records: list[Record]) -> None:
        self.records = list(records)

    def add(self, record: Record) -> None:
        self.records.append(record)

    def finish(self, records: list[Record]) -> None:
        self.records = list(records)


def open_store(output: str | None, param_names: list[str]) -> Store:
    """The store for `-o OUTPUT` (None or '-': JSON lines on stdout)."""
    if output in (None, "-"):
        return JsonLinesStore(None)
    path = Path(output)
    suffix = path.suffix.lower()
    if suffix in (".jsonl", ".ndjson"):
        return JsonLinesStore(path)
    if suffix == ".json":
        return JsonArrayStore(path)
    if suffix == ".csv":
        return CsvStore(path, param_names)
    if suffix == ".parquet":
        return ParquetStore(path, param_names)
    raise SweepUsageError(f"-o {output}: the results file must end in one of "
                          f"{', '.join(SUFFIXES)}")
