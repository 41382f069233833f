"""Bytes of a robot log (and a run's metric history) per Parquet encoding: how `lab results export` chose its own.

For each robot log given: the file as it was written, then the same table re-encoded with snappy, zstd
and gzip (lossless), zstd with BYTE_STREAM_SPLIT float columns (``zstd_split``, lossless), and both again with
float32 columns (``*_float32``: what `reports.robot_log.write` stores since 2026-12-20, as the GO2's SDK reports
its joint states; from a float64 log, values change in the 8th digit). With ``--run RUN_ID`` also the run's metric history as
`lab results export` writes it (key, step, value, timestamp) under each codec.
Run: `python benchmarks/results_size.py LOG.parquet [LOG2.parquet ...] [--run RUN_ID]`
"""

from __future__ import annotations

import argparse
import io
import os

import pyarrow as pa
import pyarrow.parquet as pq

CODECS = ("snappy", "zstd", "gzip")


def encoded_bytes(table: pa.Table, codec: str, split: bool = False) -> int:
    buf = io.BytesIO()
    floats = [f.name for f in table.schema if pa.types.is_floating(f.type)] if split else False
    pq.write_table(table, buf, compression=codec, use_byte_stream_split=floats,
                   use_dictionary=[f.name for f in table.schema if f.name not in floats] if split else True)
    return buf.tell()


def as_float32(table: pa.Table) -> pa.Table:
    fields = [pa.field(f.name, pa.float32()) if pa.types.is_float64(f.type) else f for f in table.schema]
    return table.cast(pa.schema(fields, metadata=table.schema.metadata))


def sizes(table: pa.Table) -> dict[str, int]:
    out = {codec: encoded_bytes(table, codec) for codec in CODECS}
    out["zstd_split"] = encoded_bytes(table, "zstd", split=True)
    out["zstd_float32"] = encoded_bytes(as_float32(table), "zstd")
    out["zstd_split_float32"] = encoded_bytes(as_float32(table), "zstd", split=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("logs", nargs="*")
    ap.add_argument("--run", default=None, help="also the metric history of this run")
    args = ap.parse_args()
    for path in args.logs:
        table = pq.read_table(path)
        s = sizes(table)
        print(f"{os.path.basename(path)}: {table.num_rows} rows x {table.num_columns} columns; as written "
              f"{os.path.getsize(path) / 1e6:.2f} MB; " + ", ".join(f"{k} {v / 1e6:.2f} MB" for k, v in s.items()))
    if args.run:
        from lab.store import tracking
        from lab.results.export import _metrics_frame

        frame = _metrics_frame(tracking.client(), tracking.get_run(args.run))
        table = pa.Table.from_pandas(frame, preserve_index=False)
        s = sizes(table)
        print(f"metrics of {args.run}: {table.num_rows} points; " + ", ".join(f"{k} {v / 1e6:.2f} MB" for k, v in s.items()))


if __name__ == "__main__":
    main()
