"""Recordings and lab runs as pandas DataFrames.

`load_recording(path)` reads a station's MCAP recording (`--record FILE.mcap`) with the
official `mcap` package: one DataFrame per topic. It reads the file linearly, so a recording
that is still being written, or whose station was killed (no summary section, a half-written
last chunk), gives every message up to its last complete chunk; `Recording.complete` says
whether the file ended properly.

`load_run(dir)` reads a folder of CSV files — `teleop-lab run --out DIR`, `teleop-lab export
--out DIR`, a sweep's folder — one DataFrame per file, with `summary.json` and
`manifest.toml` when present.

Both take the columns as the files name them: nothing here depends on a fixed list of fields,
so files written by a newer teleop load as well (with their new columns).
"""

from __future__ import annotations

import json
import os
import tomllib
from pathlib import Path
from typing import Any

import pandas as pd
from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

#: The metadata record holding the manifest, and its key with the manifest as TOML.
MANIFEST_METADATA = "manifest"
MANIFEST_TOML_KEY = "manifest_toml"


class Recording(dict):
    """A recording: `{topic: DataFrame}`, one row per message, a column per JSON field
    (nested fields flattened as `a.b`), plus `log_time_ns` (the MCAP log time, ns since the
    Unix epoch) and `t_s` (the station clock, s, from the messages' `t_us`)."""

    def __init__(self, path: Path):
        super().__init__()
        self.path = path
        #: The manifest (role, git commit, seeds, versions, configuration), parsed.
        self.manifest: dict[str, Any] = {}
        #: Every metadata record: name → key → value.
        self.metadata: dict[str, dict[str, str]] = {}
        #: Each topic's JSON schema, parsed (None when not JSON).
        self.schemas: dict[str, Any] = {}
        #: Whether the file ended with its footer (False: cut short, or still being written).
        self.complete = False
        #: Why reading stopped early, when it did.
        self.stopped_by: str | None = None

    @property
    def role(self) -> str | None:
        """`master` or `slave`, from the manifest."""
        return self.manifest.get("role")

    def __repr__(self) -> str:
        topics = ", ".join(f"{t}: {len(df)}" for t, df in self.items())
        return f"Recording({str(self.path)!r}, role={self.role!r}, {{{topics}}})"


def load_recording(path: str | os.PathLike) -> Recording:
    """A station's MCAP recording as one DataFrame per topic (see `Recording`)."""
    path = Path(path)
    rec = Recording(path)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    rows: dict[int, list[dict]] = {}
    times: dict[int, list[int]] = {}
    with open(path, "rb") as f:
        reader = StreamReader(f, record_size_limit=1 << 30)
        try:
            for record in reader.records:
                if isinstance(record, Message):
                    channel = channels.get(record.channel_id)
                    if channel is None or channel.message_encoding != "json":
                        continue
                    rows[record.channel_id].append(json.loads(record.data))
                    times[record.channel_id].append(record.log_time)
                elif isinstance(record, Channel):
                    channels[record.id] = record
                    rows.setdefault(record.id, [])
                    times.setdefault(record.id, [])
                elif isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Metadata):
                    rec.metadata[record.name] = dict(record.metadata)
                elif isinstance(record, Footer):
                    rec.complete = True
        except Exception as err:  # noqa: BLE001 - a cut-short file ends in any error
            rec.stopped_by = f"{type(err).__name__}: {err}"
    toml = rec.metadata.get(MANIFEST_METADATA, {}).get(MANIFEST_TOML_KEY)
    if toml:
        rec.manifest = tomllib.loads(toml)
    for cid, channel in sorted(channels.items(), key=lambda kv: kv[1].topic):
        schema = schemas.get(channel.schema_id)
        if schema is not None and schema.encoding == "jsonschema":
            try:
                rec.schemas[channel.topic] = json.loads(schema.data)
            except ValueError:
                rec.schemas[channel.topic] = None
        df = pd.json_normalize(rows[cid]) if rows[cid] else pd.DataFrame()
        df.insert(0, "log_time_ns", pd.Series(times[cid], dtype="int64"))
        if "t_us" in df.columns:
            df.insert(1, "t_s", pd.to_numeric(df["t_us"], errors="coerce") / 1e6)
        rec[channel.topic] = df
    return rec


class Run(dict):
    """A folder of CSV files: `{stem: DataFrame}` (`master`, `slave`, `params`, `results`,
    ...), with `summary` (summary.json) and `manifest` (manifest.toml) when present."""

    def __init__(self, path: Path):
        super().__init__()
        self.path = path
        self.summary: dict[str, Any] | None = None
        self.manifest: dict[str, Any] | None = None

    def __repr__(self) -> str:
        files = ", ".join(f"{k}: {len(v)}" for k, v in self.items())
        return f"Run({str(self.path)!r}, {{{files}}})"


def load_run(path: str | os.PathLike) -> Run:
    """A lab run's (or an export's, or a sweep's) folder as one DataFrame per CSV file."""
    path = Path(path)
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: not a folder (give the --out DIR of a run or export)")
    run = Run(path)
    for csv in sorted(path.glob("*.csv")):
        run[csv.stem] = pd.read_csv(csv)
    summary = path / "summary.json"
    if summary.is_file():
        run.summary = json.loads(summary.read_text())
    manifest = path / "manifest.toml"
    if manifest.is_file():
        run.manifest = tomllib.loads(manifest.read_text())
    if not run and run.summary is None:
        raise FileNotFoundError(f"{path}: no CSV file and no summary.json")
    return run
