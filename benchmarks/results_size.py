"""Bytes of a robot log (and a run's metric history) per Parquet encoding: how `lab results export` chose its own.

For each robot log given: the file as `lab eval` wrote it, then the same table re-encoded with snappy, zstd
and gzip (lossless), and zstd with float32 columns (lossy: values change in the 8th digit, so a report from
them would not equal the original cell for cell). With ``--run RUN_ID`` also the run's metric history as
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


def encoded_bytes(table: pa.Table, codec: str) -> int:
    buf = io.BytesIO()
    pq.write_table(table, buf, compression=codec)
    return buf.tell()


def as_float32(table: pa.Table) -> pa.Table:
    fields = [pa.field(f.name, pa.float32()) if pa.types.is_float64(f.type) else f for f in table.schema]
    return table.cast(pa.schema(fields, metadata=table.schema.metadata))


def sizes(table: pa.Table) -> dict[str, int]:
    out = {codec: encoded_bytes(table, codec) for codec in CODECS}
    out["zstd_float32"] = encoded_bytes(as_float32(table), "zstd")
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
        from lab.store.results import _metrics_frame

        frame = _metrics_frame(tracking.client(), tracking.get_run(args.run))
        table = pa.Table.from_pandas(frame, preserve_index=False)
        s = sizes(table)
        print(f"metrics of {args.run}: {table.num_rows} points; " + ", ".join(f"{k} {v / 1e6:.2f} MB" for k, v in s.items()))


if __name__ == "__main__":
    main()
