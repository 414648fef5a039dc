#!/usr/bin/env python3
"""Added latency of the live gateway from its candump log (scripts/bench).

The gateway logs every frame it receives with the kernel's receive timestamp
(SO_TIMESTAMPNS, CLOCK_REALTIME) before handling it, and every frame it sends
with CLOCK_REALTIME when the write returned. The sensor frame logged right
before the first output frame of an epoch is the one that completed that
epoch; latency = t(first output frame) - t(that input frame).

usage: bus_latency.py DBC LOG  ->  prints "epochs p50_us p99_us max_us"
"""
import re
import sys


def output_ids(dbc_path):
    ids = set()
    with open(dbc_path, encoding="utf-8") as f:
        for line in f:
            m = re.match(r"BO_ (\d+) ADS_\w+:", line)
            if m:
                ids.add(int(m.group(1)) & 0x1FFFFFFF)
    return ids


def main():
    ids = output_ids(sys.argv[1])
    latencies = []
    last_input_us = None
    previous_was_output = False
    with open(sys.argv[2], encoding="ascii", errors="replace") as f:
        for line in f:
            parts = line.split()
            if len(parts) < 3 or not parts[0].startswith("(") or "#" not in parts[2]:
                continue
            t_us = round(float(parts[0].strip("()")) * 1e6)
            can_id = int(parts[2].split("#", 1)[0], 16)
            if can_id in ids:
                if not previous_was_output and last_input_us is not None:
                    latencies.append(t_us - last_input_us)
                previous_was_output = True
            else:
                last_input_us = t_us
                previous_was_output = False
    if not latencies:
        print("0 - - -")
        return
    latencies.sort()

    def rank(p):
        return latencies[min(len(latencies), max(1, -(-len(latencies) * p // 100))) - 1]

    print(len(latencies), rank(50), rank(99), latencies[-1])


if __name__ == "__main__":
    main()
