#!/usr/bin/env python3
"""Two-thread parallel efficiency of the shallow-water step, robust to a noisy machine.

Parallel efficiency E = rate(2 threads) / (2 × rate(1 thread)), cell-updates per second of
`lahar bench --kernels step`. Single short runs on a virtual machine vary by tens of per cent
from one invocation to the next (frequency, the host's other guests), so one invocation's
ratio is not a measurement. This script runs the whole bench `--invocations` times, takes
each invocation's ratio (its 1- and 2-thread medians were measured minutes apart at most),
and prints the median ratio and the range over the invocations, per mesh size and scheme.

Run it with nothing else on the machine:

    python3 tools/parallel_efficiency.py                       # 10k, 50k, 200k cells
    python3 tools/parallel_efficiency.py --cells 10000 --invocations 9
"""

import argparse
import csv
import os
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cells", default="10000,50000,200000")
    ap.add_argument("--invocations", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=5, help="timed runs per configuration and invocation")
    ap.add_argument("--cell-updates", type=float, default=4e6,
                    help="cell-updates per timed run (the step count is this / cells)")
    ap.add_argument("--lahar", default=os.path.join(ROOT, "target", "release", "lahar"))
    a = ap.parse_args()
    if not os.path.exists(a.lahar):
        sys.exit(f"{a.lahar}: not found (cargo build --release first)")
    ratios = {}
    rates = {}
    load0 = os.getloadavg()[0]
    for cells in [int(c) for c in a.cells.split(",")]:
        steps = max(20, int(a.cell_updates / cells))
        for k in range(a.invocations):
            with tempfile.TemporaryDirectory() as tmp:
                out = os.path.join(tmp, "rows.csv")
                subprocess.run([a.lahar, "bench", "--cells", str(cells), "--orders", "1,2",
                                "--stepping", "runge-kutta,hancock", "--kernels", "step",
                                "--threads", "1,2", "--repeats", str(a.repeats), "--steps",
                                str(steps), "--no-bandwidth", "--csv", out],
                               check=True, stdout=subprocess.DEVNULL)
                rows = list(csv.DictReader(open(out)))
            by = {}
            for r in rows:
                scheme = "order 1" if r["order"] == "1" else f"order 2 {r['stepping']}"
                by[(int(r["cells"]), scheme, int(r["threads"]))] = float(r["cell_updates_per_s"])
            for (n, scheme, t), v in by.items():
                if t == 1 and (n, scheme, 2) in by:
                    ratios.setdefault((n, scheme), []).append(by[(n, scheme, 2)] / (2 * v))
                    rates.setdefault((n, scheme), []).append(v)
            print(f"{cells} cells: invocation {k + 1}/{a.invocations} done", file=sys.stderr, flush=True)
    load1 = os.getloadavg()[0]
    print(f"2-thread efficiency of `lahar bench --kernels step` ({time.strftime('%Y-%m-%d %H:%M')}, "
          f"{os.cpu_count()} cores, load average {load0:.1f} → {load1:.1f}); median over "
          f"{a.invocations} invocations, each the ratio of its own 1- and 2-thread medians of "
          f"{a.repeats} runs")
    print("| cells | scheme | 1 thread (cell-updates/s, median) | efficiency (median) | min – max |")
    print("|--:|:--|--:|--:|:--|")
    for (n, scheme), rs in sorted(ratios.items()):
        print(f"| {n} | {scheme} | {statistics.median(rates[(n, scheme)]):.3e} | "
              f"{100 * statistics.median(rs):.0f} % | {100 * min(rs):.0f} – {100 * max(rs):.0f} % |")


if __name__ == "__main__":
    main()
