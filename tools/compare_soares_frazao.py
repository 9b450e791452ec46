#!/usr/bin/env python3
"""Run the Soares-Frazão isolated-building scene on one or more meshes; compare with the gauges.

    python3 tools/compare_soares_frazao.py --size 0.1 --size 0.05       # mesh, run, compare
    python3 tools/compare_soares_frazao.py --size 0.05 --downstream 0   # dry channel instead
    python3 tools/compare_soares_frazao.py --size 0.1 --no-run          # compare earlier runs

For each mesh size h (from the repository root; data in ../shared/data or $LAHAR_DATA):
  1. make out/soares-frazao/mesh-h.msh with tools/make_soares_frazao_mesh.py (if missing);
  2. read the reservoir level from the gauge record (G6 at t = 0, building_gauges_h.txt) and
     write a variant of scenes/soares-frazao/soares-frazao.toml into out/soares-frazao/ with
     that level, the downstream depth asked for (default 0.02 m), the mesh and an output folder
     out/soares-frazao/run-h-dD; run `target/release/lahar run` on it (unless --no-run);
  3. interpolate the simulated depth at each gauge (gauges.csv, the cell holding the gauge,
     one record per 0.01 s of simulated time) linearly to the measured times (0 to 30 s every
     0.01 s) and print, per gauge, the RMSE of depth over time, the measured and simulated
     peak depths, and the RMSE over 0-10 s (the first wave);
  4. write out/soares-frazao/gauges_dD.png: measured vs simulated depth at G1-G6, one curve
     per mesh, and a JSON summary out/soares-frazao/summary_dD.json.
Needs numpy and matplotlib.
"""

import argparse
import csv
import json
import os
import re
import subprocess
import sys
import time

import numpy as np

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
OUT = os.path.join(ROOT, "out", "soares-frazao")
GAUGES = ("G1", "G2", "G3", "G4", "G5", "G6")


def data_dir():
    return os.path.join(
        os.environ.get("LAHAR_DATA", os.path.join(ROOT, "..", "shared", "data")),
        "soares_frazao_isolated_building",
    )


def read_measured():
    """t (s) and {gauge: depth (m)} from building_gauges_h.txt (2 header lines, tabs)."""
    path = os.path.join(data_dir(), "building_gauges_h.txt")
    t, cols = [], {g: [] for g in GAUGES}
    with open(path, encoding="latin-1") as f:
        lines = f.read().splitlines()
    for k, line in enumerate(lines[2:], 3):
        parts = line.replace(",", ".").split()
        if not parts:
            continue
        if len(parts) != 7:
            sys.exit(f"compare_soares_frazao: {path}: line {k}: expected 7 columns, found {len(parts)}")
        t.append(float(parts[0]))
        for g, v in zip(GAUGES, parts[1:]):
            cols[g].append(float(v))
    return np.array(t), {g: np.array(v) for g, v in cols.items()}


def fmt_size(h):
    return ("%g" % h)


def variant(size, downstream, order, threads, reservoir):
    src = os.path.join(ROOT, "scenes", "soares-frazao", "soares-frazao.toml")
    text = open(src, encoding="utf-8").read()
    tag = f"run-{fmt_size(size)}-d{downstream:g}-o{order}"
    msh = os.path.join(OUT, f"mesh-{fmt_size(size)}.msh")
    if not os.path.exists(msh):
        subprocess.run(
            [sys.executable, os.path.join(ROOT, "tools", "make_soares_frazao_mesh.py"), msh, "--size", str(size)],
            check=True,
        )
    out = os.path.join(OUT, tag)
    subs = [
        (r'(?m)^file = ".*"$', f'file = "{msh}"'),
        (r"(?m)^order = \d+", f"order = {order}"),
        (r'(?m)^dir = ".*"', f'dir = "{out}"'),
        (r"value = [0-9.]+ \} \], default = [0-9.]+ \}", f"value = {reservoir!r} }} ], default = {downstream!r} }}"),
    ]
    for pat, rep in subs:
        text, n = re.subn(pat, rep, text, count=1)
        if n != 1:
            sys.exit(f"compare_soares_frazao: {src}: no line matches {pat!r}")
    text = re.sub(r"(?m)^\[numerics\]$", f"[numerics]\nthreads = {threads}", text, count=1)
    path = os.path.join(OUT, f"{tag}.toml")
    with open(path + ".tmp", "w", encoding="utf-8") as f:
        f.write(text)
    os.replace(path + ".tmp", path)
    return path, out, tag


def read_sim(out):
    g = {}
    with open(os.path.join(out, "gauges.csv"), encoding="utf-8") as f:
        rd = csv.reader(f)
        head = next(rd)
        col = {h.split(" [")[0]: i for i, h in enumerate(head)}
        for r in rd:
            d = g.setdefault(r[col["gauge"]], ([], []))
            d[0].append(float(r[col["time"]]))
            d[1].append(float(r[col["depth"]]))
    return {k: (np.array(a), np.array(b)) for k, (a, b) in g.items()}


def read_log(out):
    txt = open(os.path.join(out, "soares-frazao.log"), encoding="utf-8").read()
    m = re.search(r"done: (\d+) steps .*?wall ([0-9.]+) s, ([0-9.e+]+) cell-updates/s, balance error (\S+)", txt)
    cells = re.search(r": (\d+) cells", txt)
    return {
        "steps": int(m.group(1)),
        "wall_s": float(m.group(2)),
        "cell_updates_per_s": float(m.group(3)),
        "balance_error": float(m.group(4)),
        "cells": int(cells.group(1)),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", type=float, action="append", help="mesh size (m); repeat for several")
    ap.add_argument("--downstream", type=float, default=0.02, help="initial depth downstream of the dam (m)")
    ap.add_argument("--order", type=int, choices=(1, 2), default=2)
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--no-run", action="store_true")
    a = ap.parse_args()
    sizes = a.size or [0.1, 0.05]
    t_obs, h_obs = read_measured()
    reservoir = float(h_obs["G6"][0])
    print(f"reservoir level from G6 at t = {t_obs[0]:g} s: {reservoir} m; downstream depth {a.downstream} m")
    results = []
    for size in sizes:
        scene, out, tag = variant(size, a.downstream, a.order, a.threads, reservoir)
        cmd = f"target/release/lahar run {os.path.relpath(scene, ROOT)} --quiet"
        wall = None
        if not a.no_run:
            print(f"running {cmd}", flush=True)
            t0 = time.time()
            subprocess.run([os.path.join(ROOT, "target", "release", "lahar"), "run", scene, "--quiet"], check=True)
            wall = time.time() - t0
        sim = read_sim(out)
        log = read_log(out)
        rows = {}
        for gname in GAUGES:
            ts, hs = sim[gname]
            h_i = np.interp(t_obs, ts, hs)
            err = h_i - h_obs[gname]
            early = t_obs <= 10.0
            rows[gname] = {
                "rmse": float(np.sqrt(np.mean(err**2))),
                "rmse_0_10": float(np.sqrt(np.mean(err[early] ** 2))),
                "peak_obs": float(h_obs[gname].max()),
                "peak_sim": float(hs[ts <= t_obs[-1]].max()),
            }
        results.append({"size": size, "tag": tag, "command": cmd, "wall_s": wall, "log": log, "gauges": rows, "sim": sim})
        print(f"\nmesh size {size} m ({log['cells']} cells), order {a.order}, downstream {a.downstream} m: "
              f"{log['steps']} steps, solver wall {log['wall_s']:.0f} s, balance error {log['balance_error']:.2e}")
        print(f"{'gauge':>5} {'RMSE (m)':>9} {'RMSE 0-10 s':>12} {'peak obs':>9} {'peak sim':>9}")
        for gname, r in rows.items():
            print(f"{gname:>5} {r['rmse']:9.4f} {r['rmse_0_10']:12.4f} {r['peak_obs']:9.3f} {r['peak_sim']:9.3f}")
        print(f"{'mean':>5} {np.mean([r['rmse'] for r in rows.values()]):9.4f}")
    summ = [{k: v for k, v in r.items() if k != "sim"} for r in results]
    dtag = f"d{a.downstream:g}-o{a.order}"
    with open(os.path.join(OUT, f"summary_{dtag}.json"), "w", encoding="utf-8") as f:
        json.dump({"reservoir": reservoir, "downstream": a.downstream, "runs": summ}, f, indent=1)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(3, 2, figsize=(12, 10), sharex=True)
    for ax, gname in zip(axs.flat, GAUGES):
        ax.plot(t_obs, h_obs[gname], "k-", lw=1.2, label="measured")
        for r, st in zip(results, ("r-", "b--", "g-.", "m:")):
            ts, hs = r["sim"][gname]
            ax.plot(ts, hs, st, lw=1, label=f"lahar h = {r['size']:g} m (RMSE {r['gauges'][gname]['rmse']:.3f} m)")
        ax.set_title(gname)
        ax.set_ylabel("depth (m)")
        ax.set_xlim(0, 30)
        ax.legend(fontsize=7)
    for ax in axs[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle(f"Soares-Frazão & Zech (2007) isolated building: depth at the gauges (downstream {a.downstream:g} m, order {a.order})")
    fig.tight_layout()
    png = os.path.join(OUT, f"gauges_{dtag}.png")
    fig.savefig(png, dpi=100)
    print(f"\nchart: {os.path.relpath(png, ROOT)}")


if __name__ == "__main__":
    main()
