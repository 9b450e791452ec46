#!/usr/bin/env python3
"""Two-thread parallel efficiency of the shallow-water step, robust to a noisy machine.

Parallel efficiency E = rate(2 threads) / (2 × rate(1 thread)), cell-updates per second of
`lahar bench --kernels step`. Single short runs on a virtual machine vary by tens of per cent
from one invocation to the next (frequency, the host's other guests), so one invocation's
ratio is not a measurement. This script runs the whole bench `--invocations` times and
prints, per mesh size and scheme, the median and range over the invocations of:

* the ratio of the invocation's 2- and 1-thread medians of `--repeats` runs (the two medians
  are measured one after the other, a second or so apart);
* the paired efficiency of `lahar bench --efficiency`: `--repeats` samples, each a run on
  1 thread, one on 2 threads and the control (two independent single-thread runs at once)
  a fraction of a second apart; the sample's efficiency, the host's capacity (the control's
  summed rate over twice the single rate: about 1 where the host gives the guest two whole
  cores) and their ratio, medians over the samples.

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
    paired = {}
    load0 = os.getloadavg()[0]
    for cells in [int(c) for c in a.cells.split(",")]:
        steps = max(20, int(a.cell_updates / cells))
        for k in range(a.invocations):
            with tempfile.TemporaryDirectory() as tmp:
                out = os.path.join(tmp, "rows.csv")
                text = subprocess.run([a.lahar, "bench", "--cells", str(cells), "--orders", "1,2",
                                       "--stepping", "runge-kutta,hancock", "--kernels", "step",
                                       "--threads", "1,2", "--repeats", str(a.repeats), "--steps",
                                       str(steps), "--no-bandwidth", "--efficiency", "--csv", out],
                                      check=True, capture_output=True, text=True).stdout
                rows = list(csv.DictReader(open(out)))
            for n, scheme, e, cap, rel in paired_rows(text):
                paired.setdefault((n, scheme), []).append((e, cap, rel))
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
          f"{a.invocations} invocations of {a.repeats} runs (ratio of medians) and of "
          f"{a.repeats} samples (paired)")
    print("| cells | scheme | 1 thread (cell-updates/s, median) | ratio of medians (median) | min – max "
          "| paired efficiency (median) | min – max | host capacity (median) | min – max "
          "| paired / capacity (median) |")
    print("|--:|:--|--:|--:|:--|--:|:--|--:|:--|--:|")
    pc = lambda v: f"{100 * v:.0f}"
    for (n, scheme), rs in sorted(ratios.items()):
        p = paired.get((n, scheme), [])
        cols = ["–"] * 5
        if p:
            e, cap, rel = ([x[i] for x in p] for i in range(3))
            cols = [pc(statistics.median(e)) + " %", f"{pc(min(e))} – {pc(max(e))} %",
                    pc(statistics.median(cap)) + " %", f"{pc(min(cap))} – {pc(max(cap))} %",
                    pc(statistics.median(rel)) + " %"]
        print(f"| {n} | {scheme} | {statistics.median(rates[(n, scheme)]):.3e} | "
              f"{pc(statistics.median(rs))} % | {pc(min(rs))} – {pc(max(rs))} % | " + " | ".join(cols) + " |")


def paired_rows(text):
    """(cells, scheme, efficiency, capacity, efficiency / capacity) of the paired table of
    `lahar bench --efficiency` (medians over its samples, as fractions)."""
    out = []
    inside = False
    for line in text.splitlines():
        if line.startswith("Parallel efficiency in pairs"):
            inside = True
            continue
        if not inside or not line.startswith("| step |"):
            continue
        c = [x.strip() for x in line.strip().strip("|").split("|")]
        # kernel, cells, order, threads, eff, range, capacity, range, eff / capacity
        order = c[2]
        scheme = {"1": "order 1", "2": "order 2 runge-kutta", "2 hancock": "order 2 hancock"}.get(order, order)
        frac = lambda s: float(s.rstrip(" %")) / 100
        out.append((int(c[1]), scheme, frac(c[4]), frac(c[6]), frac(c[8])))
    return out


if __name__ == "__main__":
    main()
