"""Reads the Parquet data lake of `ads-gateway decode --format parquet` with
an independent reader (pyarrow's dataset API, Hive partitioning) and checks
every value against the `--format jsonl` decode of the same log.

    python3 tests/python/check_parquet.py LAKE_DIR DECODE.jsonl DBC_UNITS.json

DBC_UNITS.json: {"<message>": {"<signal>": "<unit>", ...}, ...} as the DBC
says. Prints `checked N rows, M values, K tables`; exits 1 on a mismatch.
"""

import json
import math
import sys
from decimal import Decimal

import pyarrow.dataset as ds


def fail(text):
    print("MISMATCH: " + text)
    sys.exit(1)


def main(lake, jsonl_path, units_path):
    expected = {}
    with open(jsonl_path) as f:
        for line in f:
            # Exact times: parse `t` as a decimal, not a float.
            row = json.loads(line, parse_float=Decimal)
            if row.get("message") and "signals" in row:
                t_ns = int(row["t"] * 1_000_000_000)
                expected.setdefault(row["message"], []).append((t_ns, row["signals"]))
    units = json.load(open(units_path))
    dataset = ds.dataset(lake, format="parquet", partitioning="hive")
    table = dataset.to_table()
    names = sorted(set(table.column("message").to_pylist()))
    if names != sorted(expected):
        fail(f"tables {names} != messages {sorted(expected)}")
    rows = values = 0
    for name in names:
        sub = ds.dataset(f"{lake}/message={name}", format="parquet", partitioning="hive")
        for fragment in sub.get_fragments():
            metadata = fragment.physical_schema.metadata or {}
            for signal, unit in units[name].items():
                if unit and metadata.get(f"unit.{signal}".encode()) != unit.encode():
                    fail(f"{name}.{signal}: unit {metadata.get(f'unit.{signal}'.encode())} != {unit}")
        got = sub.to_table().sort_by("t").to_pylist()
        want = sorted(expected[name], key=lambda r: r[0])
        if len(got) != len(want):
            fail(f"{name}: {len(got)} rows, jsonl has {len(want)}")
        for row, (t_ns, signals) in zip(got, want):
            for signal, value in signals.items():
                cell = row[signal]
                if value is None:
                    ok = cell is None or math.isnan(cell)
                elif isinstance(value, Decimal):
                    ok = cell == float(value)
                else:
                    ok = cell == value
                if not ok:
                    fail(f"{name} at t={t_ns} ns: {signal} = {cell!r}, jsonl has {value!r}")
                values += 1
            rows += 1
        times = sub.to_table().column("t").cast("int64").to_pylist()
        if sorted(times) != [r[0] for r in want]:
            fail(f"{name}: times differ from the jsonl times")
    print(f"checked {rows} rows, {values} values, {len(names)} tables")


if __name__ == "__main__":
    main(*sys.argv[1:4])
