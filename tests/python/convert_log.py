"""Converts a bus log with python-can, as users do: `can.LogReader` reads
IN (format by extension), `can.Logger` writes OUT (format by extension:
.asc, .blf, .log for candump with python-can's ` R`/` T` suffix).

Used by tests/logformat_python_can.rs. ASC dates are written in UTC (python-can's
default is the local zone; ASC dates carry none, and ads-gateway reads them
as UTC).

    python3 tests/python/convert_log.py IN OUT
"""

import datetime
import sys

import can


def main(source, target):
    options = {}
    if target.lower().endswith(".asc"):
        options["tz"] = datetime.timezone.utc
    count = 0
    with can.Logger(target, **options) as writer:
        for message in can.LogReader(source):
            writer.on_message_received(message)
            count += 1
    print(f"{count} frames {source} -> {target}")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
