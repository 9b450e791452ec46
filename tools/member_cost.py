#!/usr/bin/env python3
"""Cost of each model member: per cell-update and at equal accuracy.

Two panels, written to docs/img/member_cost.{png,svg} (numbers in docs/data/member_cost.json):

* left — work-precision on the one problem every member with a fluid solves exactly alike:
  the Stoker dam break 1 m | 0.1 m, 100 m x 20 m, t = 5 s, walls, with pure water (no mixture
  layer: h_m = 0, the water in the top layer h_f). L1 error of the whole column h_m + h_f
  against Stoker vs CPU time, on the generated meshes of `lahar bench --cells`, for the
  shallow-water solver at orders 1 and 2 and for the two-phase members (first order, the only
  order they have). Where the members coincide with the shallow-water solver at order 1 their
  errors are the same to round-off (src/bench.rs test), so the curves differ only by cost.
* right — cost per cell-update of every member relative to the shallow-water solver at
  order 1, for the layer sets of `lahar bench --layers` (mixture everywhere, pure water, all
  dry, half dry), from CPU time (median of --repeats runs of --steps steps).

Usage (from the repository root; builds target/release/lahar if it is missing):
    python3 tools/member_cost.py                      # both panels (a few minutes)
    python3 tools/member_cost.py --plot-only          # redraw from the JSON
"""

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
FLUID_MEMBERS = ["tp-shallow-water", "two-layer", "submarine-avalanche", "two-velocity",
                 "three-velocity"]
ALL_MEMBERS = FLUID_MEMBERS[:3] + ["dry-granular"] + FLUID_MEMBERS[3:]
LAYERS = ["mixture", "pure-water", "dry", "half-dry"]


def lahar_binary():
    exe = os.environ.get("LAHAR_BIN", os.path.join(ROOT, "target", "release", "lahar"))
    if not os.path.exists(exe):
        subprocess.run(["cargo", "build", "--release"], cwd=ROOT, check=True)
    return exe


def bench(args):
    """Run `lahar bench ARGS --csv F` and return its rows as dicts."""
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "rows.csv")
        cmd = [lahar_binary(), "bench", "--threads", "1", "--no-bandwidth", "--csv", out] + args
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        with open(out) as f:
            return list(csv.DictReader(f))


def number(row, key):
    v = row.get(key, "")
    return float(v) if v not in ("", None) else None


def measure(sizes, repeats, steps):
    cells = ",".join(str(n) for n in sizes)
    accuracy = []
    # shallow-water solver, orders 1 and 2
    for r in bench(["--cells", cells, "--kernels", "run", "--t-end", "5", "--orders", "1,2",
                    "--repeats", str(repeats)]):
        accuracy.append(dict(curve=f"shallow water, order {r['order']}", cells=int(r["cells"]),
                             steps=int(r["steps"]), cpu_s=number(r, "cpu_s") or number(r, "median_s"),
                             l1=number(r, "l1")))
    # two-phase members with pure water (their table repeats the SW order-1 row: skipped)
    for r in bench(["--cells", cells, "--kernels", "run", "--t-end", "5", "--member",
                    ",".join(FLUID_MEMBERS), "--layers", "pure-water", "--repeats", str(repeats)]):
        if r["member"] == "shallow-water":
            continue
        accuracy.append(dict(curve=f"{r['member']} (pure water)", cells=int(r["cells"]),
                             steps=int(r["steps"]), cpu_s=number(r, "cpu_s") or number(r, "median_s"),
                             l1=number(r, "l1")))
    cost = []
    ref = None
    for r in bench(["--cells", "10000", "--kernels", "step", "--steps", str(steps), "--member",
                    ",".join(ALL_MEMBERS), "--layers", ",".join(LAYERS), "--repeats", "7"]):
        rate = int(r["cells"]) * int(r["steps"]) / (number(r, "cpu_s") or number(r, "median_s"))
        if r["member"] == "shallow-water":
            ref = rate
        # `lahar bench` pairs every member run with a reference run right before it and gives
        # the median of the pairs' ratios (a burst of load from other tenants weighs on both
        # sides of a pair); the ratio of the medians only where that column is empty
        paired = number(r, "cost_vs_sw_cpu")
        cost.append(dict(member=r["member"], layers=r["layers"] or "(SW solver, order 1)",
                         cells=int(r["cells"]), cpu_s=number(r, "cpu_s"), per_cpu_s=rate,
                         ratio=paired if paired is not None else ref / rate))
    # the SW solver at order 2 on the same 10k mesh, as a second reference line
    for r in bench(["--cells", "10000", "--kernels", "step", "--steps", str(steps), "--orders", "1,2",
                    "--repeats", "5"]):
        cost.append(dict(member="shallow-water", layers=f"SW solver order {r['order']} (own run)",
                         cells=int(r["cells"]), cpu_s=number(r, "cpu_s"),
                         per_cpu_s=int(r["cells"]) * int(r["steps"])
                         / (number(r, "cpu_s") or number(r, "median_s")),
                         ratio=None))
    return accuracy, cost


def plot(data, base):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(14, 5.8))
    groups = {}
    for r in data["accuracy"]:
        groups.setdefault(r["curve"], []).append(r)
    for name in sorted(groups):
        pts = sorted(groups[name], key=lambda r: r["cells"])
        sw = name.startswith("shallow water")
        ax.loglog([r["cpu_s"] for r in pts], [r["l1"] for r in pts], marker="s" if sw else "o",
                  ls="-" if sw else "--", lw=2.2 if sw else 1.2, ms=5, label=name)
    ax.set_xlabel("CPU time of the run (s, single thread)")
    ax.set_ylabel("L1 error of h_m + h_f (m)")
    ax.set_title("Stoker dam break, pure water, t = 5 s: every member")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    # right: cost per cell-update relative to SW order 1, grouped by member
    rows = [r for r in data["cost"] if r["ratio"] is not None and r["member"] != "shallow-water"]
    members = [m for m in ALL_MEMBERS if any(r["member"] == m for r in rows)]
    width = 0.2
    for k, layers in enumerate(LAYERS):
        xs, ys = [], []
        for i, m in enumerate(members):
            for r in rows:
                if r["member"] == m and r["layers"] == layers:
                    xs.append(i + (k - 1.5) * width)
                    ys.append(r["ratio"])
        bx.bar(xs, ys, width=width, label=layers)
    o2 = [r for r in data["cost"] if r["layers"] == "SW solver order 2 (own run)"]
    o1 = [r for r in data["cost"] if r["layers"] == "SW solver order 1 (own run)"]
    bx.axhline(1.0, color="k", lw=1.0)
    bx.text(len(members) - 0.5, 1.05, "shallow water, order 1", ha="right", fontsize=8)
    if o1 and o2:
        ratio2 = o1[0]["per_cpu_s"] / o2[0]["per_cpu_s"]
        bx.axhline(ratio2, color="k", lw=1.0, ls="--")
        bx.text(len(members) - 0.5, ratio2 * 1.02, f"shallow water, order 2 ({ratio2:.1f}x)",
                ha="right", fontsize=8)
    bx.axhline(3.0, color="r", lw=1.0, ls=":")
    bx.text(-0.4, 3.05, "3x (issue 6)", color="r", fontsize=8)
    bx.set_xticks(range(len(members)))
    bx.set_xticklabels(members, rotation=20, fontsize=8)
    bx.set_ylabel("CPU time per cell-update / shallow water order 1")
    bx.set_title("Cost per cell-update, 10k cells, 1 thread")
    bx.legend(fontsize=8, title="layers")
    bx.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    for ext in ("png", "svg"):
        fig.savefig(f"{base}.{ext}", dpi=110)
    plt.close(fig)


def print_tables(data):
    print("\nStoker, pure water: | curve | cells | steps | CPU s | L1(h_m + h_f) |")
    for r in sorted(data["accuracy"], key=lambda r: (r["curve"], r["cells"])):
        print(f"| {r['curve']} | {r['cells']} | {r['steps']} | {r['cpu_s']:.3f} | {r['l1']:.3e} |")
    print("\nCost per cell-update, 10k cells, 1 thread: | member | layers | cell-updates per CPU-s | x SW order 1 |")
    for r in data["cost"]:
        ratio = "-" if r["ratio"] is None else f"{r['ratio']:.2f}"
        print(f"| {r['member']} | {r['layers']} | {r['per_cpu_s']:.3e} | {ratio} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", default="2500,5000,10000,20000,40000")
    ap.add_argument("--repeats", type=int, default=1, help="timed runs per accuracy point (median)")
    ap.add_argument("--steps", type=int, default=100, help="steps per timed cost run")
    ap.add_argument("--json", default=os.path.join(ROOT, "docs", "data", "member_cost.json"))
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "img", "member_cost"))
    ap.add_argument("--plot-only", action="store_true")
    a = ap.parse_args()
    if a.plot_only:
        with open(a.json) as f:
            data = json.load(f)
    else:
        load0 = os.getloadavg()[0]
        accuracy, cost = measure([int(s) for s in a.sizes.split(",")], a.repeats, a.steps)
        data = dict(meta=dict(machine=f"{os.cpu_count()} cores", date=time.strftime("%Y-%m-%d %H:%M"),
                              load_average=[load0, os.getloadavg()[0]]),
                    accuracy=accuracy, cost=cost)
        os.makedirs(os.path.dirname(a.json), exist_ok=True)
        with open(a.json + ".tmp", "w") as f:
            json.dump(data, f, indent=1)
        os.replace(a.json + ".tmp", a.json)
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    plot(data, a.out)
    print_tables(data)


if __name__ == "__main__":
    sys.exit(main())
