#!/usr/bin/env python3
"""Run the Malpasset dam-break scene and compare it with the observations.

    python3 tools/compare_malpasset.py --mesh small --order 2          # convert, run, compare
    python3 tools/compare_malpasset.py --mesh large --order 1 --threads 1
    python3 tools/compare_malpasset.py --mesh small --order 2 --stepping hancock --time-levels 4
    python3 tools/compare_malpasset.py --mesh small --order 2 --no-run # compare an earlier run
    python3 tools/compare_malpasset.py --markdown   # tables of every finished run (docs/validation.md)
    python3 tools/compare_malpasset.py --window 1500 small-o1 small-o2-t1500   # runs over 0-1500 s

Steps (from the repository root; the data folder is ../shared/data or $LAHAR_DATA):
  1. convert geo_malpasset-MESH.slf/.cli into out/malpasset/malpasset-MESH.msh with
     tools/slf_to_msh.py (skipped when the mesh exists);
  2. write a variant of scenes/malpasset/MESH.toml with the order (and thread count) asked
     for into out/malpasset/MESH-oN.toml (absolute mesh path, output dir out/malpasset/MESH-oN)
     and run `target/release/lahar run` on it (skipped with --no-run);
  3. read the run's gauges.csv (one record per simulated second) and UGRID NetCDF
     (max_depth, arrival_time, bed per cell) and print, per observation point:
       - observed vs simulated maximum free-surface level, simulated = bed + max_depth of the
         cell holding the point (the maximum is taken every time step by lahar);
       - for the scale-model gauges S6-S14: observed vs simulated arrival time. Arrival is
         defined as in the observations' source (barbagroup malpasset_dam_break.py, see
         SOURCE.md): the first gauge record with a depth above zero; here "above zero" is above
         the solver's dry depth ([numerics] dry_depth, 1e-6 m). The times are counted from the
         break (t = 0). The arrival with a 0.01 m threshold is printed too;
       - the mean absolute error (MAE) of the maximum level over P1-P11, P15 and S6-S14 (points
         below their observed level), and apart over P12, P13, P14, P16, P17 (which sit above
         their observed high-water mark on the mesh bed, SOURCE.md), and the MAE of arrival;
       - whether the flood reaches the sea: the first time a land cell (bed >= 0) sharing a node
         with the sea (the cells initially wet east of x = 10 000 m) is reached (arrival_time
         map, depth > [output] arrival_threshold = 0.01 m);
       - the volume balance error from the run log.
  4. write PNG charts out/malpasset/MESH-oN_levels.png (observed vs simulated max levels),
     MESH-oN_arrival.png (arrival times) and MESH-oN_gauges.png (free-surface records at S6-S14),
     and a JSON summary MESH-oN_summary.json (used by docs/validation.md).
Needs numpy, netCDF4 and matplotlib.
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
HIGH_POINTS = ("P12", "P13", "P14", "P16", "P17")
LITERATURE_TRANSFORMERS = {"TA": 100.0, "TB": 1240.0, "TC": 1420.0}


def data_dir():
    return os.environ.get("LAHAR_DATA", os.path.join(ROOT, "..", "shared", "data"))


def read_observations(path):
    rows = [line for line in open(path, encoding="utf-8") if not line.startswith("#")]
    obs = []
    for r in csv.DictReader(rows):
        obs.append(
            {
                "name": r["kind"] + r["id"],
                "kind": r["kind"],
                "x": float(r["x_m"]),
                "y": float(r["y_m"]),
                "max_level": float(r["max_level_m"]) if r["max_level_m"] else None,
                "arrival": float(r["arrival_s"]) if r["arrival_s"] else None,
            }
        )
    return obs


def ensure_mesh(mesh):
    msh = os.path.join(ROOT, "out", "malpasset", f"malpasset-{mesh}.msh")
    if not os.path.exists(msh):
        os.makedirs(os.path.dirname(msh), exist_ok=True)
        slf = os.path.join(data_dir(), "malpasset", f"geo_malpasset-{mesh}.slf")
        subprocess.run(
            [sys.executable, os.path.join(ROOT, "tools", "slf_to_msh.py"), slf, msh], check=True
        )
    return msh


def variant_scene(mesh, order, threads, end=None, checkpoint_minutes=0.0, time_levels=1,
                  stepping=None):
    """Write the scene variant; return (scene path, output folder, tag)."""
    src = os.path.join(ROOT, "scenes", "malpasset", f"{mesh}.toml")
    text = open(src, encoding="utf-8").read()
    tag = f"{mesh}-o{order}" + ("" if stepping is None else f"-{stepping}") + (
        "" if time_levels == 1 else f"-lts{time_levels}") + (
        "" if end is None else f"-t{end:g}")
    out = os.path.join(ROOT, "out", "malpasset", tag)
    msh = ensure_mesh(mesh)
    text, n1 = re.subn(r'(?m)^file = ".*"$', f'file = "{msh}"', text, count=1)
    text, n2 = re.subn(r"(?m)^order = \d+", f"order = {order}", text, count=1)
    text, n3 = re.subn(r'(?m)^dir = ".*"', f'dir = "{out}"', text, count=1)
    if (n1, n2, n3) != (1, 1, 1):
        sys.exit(f"compare_malpasset: {src}: cannot find the mesh file, order or output dir line")
    extra = "" if time_levels == 1 else f"\ntime_levels = {time_levels}"
    if stepping is not None:
        extra += f'\nstepping = "{stepping}"'
    text = re.sub(r"(?m)^\[numerics\]$", f"[numerics]\nthreads = {threads}{extra}", text, count=1)
    if end is not None:
        text = re.sub(r"(?m)^end = .*$", f"end = {end}", text, count=1)
    if checkpoint_minutes > 0:
        text += f"\n[checkpoint]\nwall_minutes = {checkpoint_minutes:g}\n"
    path = os.path.join(ROOT, "out", "malpasset", f"{tag}.toml")
    with open(path + ".tmp", "w", encoding="utf-8") as f:
        f.write(text)
    os.replace(path + ".tmp", path)
    return path, out, tag


def run(scene, resume=False):
    # LAHAR_BIN: a copy of the binary, so that rebuilding during a long run is safe
    exe = os.environ.get("LAHAR_BIN", os.path.join(ROOT, "target", "release", "lahar"))
    t0 = time.time()
    subprocess.run([exe, "run", scene, "--quiet"] + (["--resume"] if resume else []), check=True)
    return time.time() - t0


def read_gauges(out):
    """gauges.csv -> {name: dict(cell, t, depth, eta)}."""
    path = os.path.join(out, "gauges.csv")
    g = {}
    with open(path, encoding="utf-8") as f:
        rd = csv.reader(f)
        head = next(rd)
        col = {h.split(" [")[0]: i for i, h in enumerate(head)}
        for r in rd:
            d = g.setdefault(r[col["gauge"]], {"cell": int(r[col["cell"]]), "t": [], "depth": [], "eta": []})
            d["t"].append(float(r[col["time"]]))
            d["depth"].append(float(r[col["depth"]]))
            d["eta"].append(float(r[col["eta"]]))
    for d in g.values():
        for k in ("t", "depth", "eta"):
            d[k] = np.array(d[k])
    return g


def read_log(out, name):
    txt = open(os.path.join(out, f"{name}.log"), encoding="utf-8").read()
    m = re.search(r"done: (\d+) steps .*?wall ([0-9.]+) s, ([0-9.e+]+) cell-updates/s, balance error (\S+)", txt)
    dry = 1e-6
    return {
        "steps": int(m.group(1)),
        "wall_s": float(m.group(2)),
        "cell_updates_per_s": float(m.group(3)),
        "balance_error": float(m.group(4)),
        "dry_depth": dry,
    }


def first_above(t, depth, thr):
    k = np.nonzero(depth > thr)[0]
    return float(t[k[0]]) if k.size else None


def compare(mesh, order, out, tag, obs, wall_cmd=None, charts=True):
    import netCDF4

    name = f"malpasset-{mesh}"
    g = read_gauges(out)
    log = read_log(out, name)
    nc = netCDF4.Dataset(os.path.join(out, f"{name}.nc"))
    bed = np.asarray(nc["bed"][:], dtype=float)
    maxd = np.ma.filled(nc["max_depth"][:].astype(float), np.nan)
    arr = np.ma.filled(nc["arrival_time"][:].astype(float), np.nan)
    h0 = np.asarray(nc["depth"][0, :], dtype=float)
    cx = np.asarray(nc["mesh2d_face_x"][:], dtype=float)
    faces = np.asarray(nc["mesh2d_face_nodes"][:], dtype=np.int64)
    nc.close()

    rows = []
    for o in obs:
        d = g[o["name"]]
        c = d["cell"]
        sim_max = bed[c] + maxd[c] if np.isfinite(maxd[c]) else None
        a = first_above(d["t"], d["depth"], log["dry_depth"])
        a01 = first_above(d["t"], d["depth"], 0.01)
        rows.append(
            {
                "name": o["name"],
                "bed": float(bed[c]),
                "obs_max": o["max_level"],
                "sim_max": None if sim_max is None else float(sim_max),
                "obs_arrival": o["arrival"],
                "sim_arrival": a,
                "sim_arrival_1cm": a01,
            }
        )

    def mae(names, key_o, key_s):
        e = [abs(r[key_s] - r[key_o]) for r in rows if r["name"] in names and r[key_o] is not None and r[key_s] is not None]
        return (float(np.mean(e)) if e else None), len(e)

    low = [r["name"] for r in rows if r["obs_max"] is not None and r["name"] not in HIGH_POINTS]
    pts = [r["name"] for r in rows if r["name"].startswith("P") and r["name"] not in HIGH_POINTS]
    sg = [r["name"] for r in rows if r["name"].startswith("S")]
    summary = {
        "mesh": mesh,
        "order": order,
        "rows": rows,
        "mae_max_level_below": mae(low, "obs_max", "sim_max"),
        "mae_max_level_P_below": mae(pts, "obs_max", "sim_max"),
        "mae_max_level_S": mae(sg, "obs_max", "sim_max"),
        "mae_max_level_high_points": mae(list(HIGH_POINTS), "obs_max", "sim_max"),
        "mae_arrival_S": mae(sg, "obs_arrival", "sim_arrival"),
        "mae_arrival_S_1cm": mae(sg, "obs_arrival", "sim_arrival_1cm"),
        "log": log,
        "command": wall_cmd,
    }
    # flood reaches the sea: the first arrival at a land cell (bed >= 0) that shares a node
    # with a cell of the sea (initially wet, east of x = 10 km)
    sea = (h0 > 0) & (cx > 10000.0)
    sea_nodes = np.zeros(faces.max() + 1, dtype=bool)
    sea_nodes[faces[sea].ravel()] = True
    coast = (~sea) & (bed >= 0.0) & sea_nodes[faces].any(axis=1)
    reached = coast & np.isfinite(arr)
    summary["coast_cells"] = int(coast.sum())
    summary["coast_cells_reached"] = int(reached.sum())
    summary["sea_reached_s"] = float(arr[reached].min()) if reached.any() else None
    print_table(summary)
    base = os.path.join(ROOT, "out", "malpasset", tag)
    with open(base + "_summary.json", "w", encoding="utf-8") as f:
        json.dump(summary, f, indent=1)
    if charts:
        plot(summary, g, base)
    return summary


def fmt(v, p=1):
    return "-" if v is None else f"{v:.{p}f}"


def print_table(s):
    print(f"Malpasset, {s['mesh']} mesh, order {s['order']}")
    print(f"{'point':>6} {'bed':>7} {'obs max':>8} {'sim max':>8} {'diff':>7} {'obs arr':>8} {'sim arr':>8} {'arr 1cm':>8}")
    for r in s["rows"]:
        diff = None if r["obs_max"] is None or r["sim_max"] is None else r["sim_max"] - r["obs_max"]
        note = "  (above its mark on the mesh bed)" if r["name"] in HIGH_POINTS else ""
        if r["name"] in LITERATURE_TRANSFORMERS:
            note = f"  (literature ~{LITERATURE_TRANSFORMERS[r['name']]:.0f} s, unchecked)"
        print(
            f"{r['name']:>6} {fmt(r['bed'],2):>7} {fmt(r['obs_max'],2):>8} {fmt(r['sim_max'],2):>8} {fmt(diff,2):>7} "
            f"{fmt(r['obs_arrival'],0):>8} {fmt(r['sim_arrival'],0):>8} {fmt(r['sim_arrival_1cm'],0):>8}{note}"
        )
    for k, label in (
        ("mae_max_level_below", "MAE max level, P1-P11, P15, S6-S14 (m)"),
        ("mae_max_level_P_below", "MAE max level, P1-P11, P15 (m)"),
        ("mae_max_level_S", "MAE max level, S6-S14 (m)"),
        ("mae_max_level_high_points", "MAE max level, P12 P13 P14 P16 P17 (m)"),
        ("mae_arrival_S", "MAE arrival S6-S14, depth > dry depth (s)"),
        ("mae_arrival_S_1cm", "MAE arrival S6-S14, depth > 0.01 m (s)"),
    ):
        v, n = s[k]
        print(f"{label}: {fmt(v, 2)} over {n} points")
    if "sea_reached_s" in s:
        print(
            f"flood reaches the sea: first arrival at a coastal land cell {fmt(s['sea_reached_s'], 0)} s "
            f"({s['coast_cells_reached']} of {s['coast_cells']} coastal cells reached)"
        )
    lg = s["log"]
    print(
        f"run: {lg['steps']} steps, wall {lg['wall_s']:.0f} s, {lg['cell_updates_per_s']:.3e} cell-updates/s, "
        f"volume balance error {lg['balance_error']:.3e}"
    )


def plot(s, g, base):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in s["rows"] if r["obs_max"] is not None]
    fig, ax = plt.subplots(figsize=(11, 4.5))
    x = np.arange(len(rows))
    ax.plot(x, [r["obs_max"] for r in rows], "ko-", label="observed")
    ax.plot(x, [np.nan if r["sim_max"] is None else r["sim_max"] for r in rows], "rx", ms=9, mew=2, label="lahar")
    ax.plot(x, [r["bed"] for r in rows], "_", color="0.5", ms=12, label="mesh bed at the point")
    for k, r in enumerate(rows):
        if r["name"] in HIGH_POINTS:
            ax.axvspan(k - 0.4, k + 0.4, color="0.9")
    ax.set_xticks(x, [r["name"] for r in rows], rotation=90)
    ax.set_ylabel("maximum free-surface level (m)")
    ax.set_title(f"Malpasset, {s['mesh']} mesh, order {s['order']}: maximum levels (grey: points above their mark on the mesh bed)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(base + "_levels.png", dpi=110)
    plt.close(fig)

    rows = [r for r in s["rows"] if r["obs_arrival"] is not None]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    x = np.arange(len(rows))
    ax.plot(x, [r["obs_arrival"] for r in rows], "ko-", label="observed (scale model)")
    ax.plot(x, [np.nan if r["sim_arrival"] is None else r["sim_arrival"] for r in rows], "rx", ms=9, mew=2, label="lahar, depth > dry depth")
    ax.plot(x, [np.nan if r["sim_arrival_1cm"] is None else r["sim_arrival_1cm"] for r in rows], "b+", ms=9, mew=2, label="lahar, depth > 0.01 m")
    ax.set_xticks(x, [r["name"] for r in rows])
    ax.set_ylabel("arrival time after the break (s)")
    ax.set_title(f"Malpasset, {s['mesh']} mesh, order {s['order']}: arrival times")
    ax.legend()
    fig.tight_layout()
    fig.savefig(base + "_arrival.png", dpi=110)
    plt.close(fig)

    names = [r["name"] for r in s["rows"] if r["name"].startswith("S")]
    fig, axs = plt.subplots(3, 3, figsize=(12, 9), sharex=True)
    for ax, n in zip(axs.flat, names):
        d = g[n]
        r = next(r for r in s["rows"] if r["name"] == n)
        wet = d["depth"] > 0
        ax.plot(d["t"], np.where(wet, d["eta"], np.nan), "r-", lw=1, label="lahar η")
        ax.axhline(r["obs_max"], color="k", ls="--", lw=1, label="observed max")
        if r["obs_arrival"] is not None:
            ax.axvline(r["obs_arrival"], color="k", ls=":", lw=1, label="observed arrival")
        ax.axhline(r["bed"], color="0.5", lw=0.8)
        ax.set_title(n)
    axs[0, 0].legend(fontsize=7)
    for ax in axs[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle(f"Malpasset, {s['mesh']} mesh, order {s['order']}: free surface at the scale-model gauges")
    fig.tight_layout()
    fig.savefig(base + "_gauges.png", dpi=100)
    plt.close(fig)


def markdown(tags=None):
    """Print the tables of docs/validation.md from the out/malpasset/TAG_summary.json of the
    given runs (default: every known run that exists)."""
    runs = []
    for tag in tags or ("small-o1", "small-o1-lts4", "small-o2", "small-o2-hancock",
                        "small-o2-hancock-lts4", "small-o2-t1500", "large-o1", "large-o1-lts4",
                        "large-o2", "large-o2-hancock-lts4"):
        p = os.path.join(ROOT, "out", "malpasset", f"{tag}_summary.json")
        if os.path.exists(p):
            runs.append((tag, json.load(open(p, encoding="utf-8"))))
    if not runs:
        sys.exit("compare_malpasset: no out/malpasset/*_summary.json yet")
    head = "| point | bed (m) | observed max (m) | " + " | ".join(f"{t} max (m)" for t, _ in runs)
    head += " | observed arrival (s) | " + " | ".join(f"{t} arrival (s)" for t, _ in runs) + " |"
    print(head)
    print("|" + "---|" * (3 + 2 * len(runs) + 1))
    for k, r0 in enumerate(runs[0][1]["rows"]):
        name = r0["name"] + (" *" if r0["name"] in HIGH_POINTS else "")
        cells = [name, fmt(r0["bed"], 2), fmt(r0["obs_max"], 2)]
        cells += [fmt(s["rows"][k]["sim_max"], 2) for _, s in runs]
        cells += [fmt(r0["obs_arrival"], 0)]
        cells += [fmt(s["rows"][k]["sim_arrival"], 0) for _, s in runs]
        print("| " + " | ".join(cells) + " |")
    print()
    print("| run | MAE max level P1-P11, P15, S6-S14 (m) | MAE max P (below) (m) | MAE max S (m) | MAE max P12 P13 P14 P16 P17 (m) | MAE arrival S6-S14 (s) | MAE arrival, 0.01 m (s) | coast reached (s) | balance error | steps | solver wall (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for t, s in runs:
        lg = s["log"]
        print(
            f"| {t} | {fmt(s['mae_max_level_below'][0], 2)} | {fmt(s['mae_max_level_P_below'][0], 2)} | "
            f"{fmt(s['mae_max_level_S'][0], 2)} | {fmt(s['mae_max_level_high_points'][0], 2)} | "
            f"{fmt(s['mae_arrival_S'][0], 1)} | {fmt(s['mae_arrival_S_1cm'][0], 1)} | {fmt(s.get('sea_reached_s'), 0)} | "
            f"{lg['balance_error']:.1e} | {lg['steps']} | {lg['wall_s']:.0f} |"
        )


def window(tags, t_max):
    """Markdown table comparing runs over 0..t_max only (e.g. a shorter second-order run with
    the full first-order one): maximum level from the 1 s gauge records with t <= t_max, and
    arrival (depth above the dry depth) if before t_max."""
    obs = read_observations(os.path.join(data_dir(), "malpasset", "malpasset_observations.csv"))
    runs = []
    for tag in tags:
        mesh = tag.split("-")[0]
        runs.append((tag, read_gauges(os.path.join(ROOT, "out", "malpasset", tag))))
    print(f"| point | observed max (m) | " + " | ".join(f"{t} max, t ≤ {t_max:g} s" for t, _ in runs)
          + " | observed arrival (s) | " + " | ".join(f"{t} arrival (s)" for t, _ in runs) + " |")
    print("|" + "---|" * (2 + 2 * len(runs) + 1))
    err = {t: {"max": [], "arr": []} for t, _ in runs}
    for o in obs:
        if o["max_level"] is None:
            continue
        cells = [o["name"] + (" *" if o["name"] in HIGH_POINTS else ""), fmt(o["max_level"], 2)]
        arrs = []
        for t, g in runs:
            d = g[o["name"]]
            k = d["t"] <= t_max + 1e-9
            m = float(d["eta"][k].max())
            cells.append(fmt(m, 2))
            if o["name"] not in HIGH_POINTS:
                err[t]["max"].append(abs(m - o["max_level"]))
            a = first_above(d["t"][k], d["depth"][k], 1e-6)
            arrs.append(a)
            if o["arrival"] is not None and a is not None:
                err[t]["arr"].append(abs(a - o["arrival"]))
        cells.append(fmt(o["arrival"], 0))
        cells += [fmt(a, 0) for a in arrs]
        print("| " + " | ".join(cells) + " |")
    print()
    for t, _ in runs:
        e = err[t]
        print(f"- {t}, t ≤ {t_max:g} s: MAE of the maximum level over P1-P11, P15, S6-S14 "
              f"{np.mean(e['max']):.2f} m ({len(e['max'])} points); MAE of arrival {np.mean(e['arr']):.1f} s "
              f"({len(e['arr'])} gauges arrived)")


def main():
    if "--window" in sys.argv:
        k = sys.argv.index("--window")
        window(sys.argv[k + 2:], float(sys.argv[k + 1]))
        return
    if "--markdown" in sys.argv:
        # --markdown [TAG ...]: the tables of these runs only
        markdown(sys.argv[sys.argv.index("--markdown") + 1:])
        return
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--mesh", choices=("small", "large"), default="small")
    ap.add_argument("--order", type=int, choices=(1, 2), default=2)
    ap.add_argument("--threads", type=int, default=0, help="solver threads (0: all cores)")
    ap.add_argument("--end", type=float, help="override the end time (s), for a quick look")
    ap.add_argument("--no-run", action="store_true", help="compare an existing run")
    ap.add_argument("--checkpoint-minutes", type=float, default=0.0,
                    help="write a checkpoint every so many wall minutes (long runs)")
    ap.add_argument("--resume", action="store_true",
                    help="continue the run from its newest checkpoint")
    ap.add_argument("--time-levels", type=int, default=1,
                    help="local time stepping levels (order 1, or order 2 with --stepping "
                         "hancock; 1 = one global step)")
    ap.add_argument("--stepping", choices=("runge-kutta", "hancock"),
                    help="time integration of order 2 (default: the scene's)")
    ap.add_argument("--no-charts", action="store_true")
    a = ap.parse_args()
    obs = read_observations(os.path.join(data_dir(), "malpasset", "malpasset_observations.csv"))
    scene, out, tag = variant_scene(a.mesh, a.order, a.threads, a.end, a.checkpoint_minutes,
                                    a.time_levels, a.stepping)
    cmd = f"target/release/lahar run {os.path.relpath(scene, ROOT)} --quiet"
    if not a.no_run:
        print(f"running {cmd}", flush=True)
        w = run(scene, a.resume)
        print(f"wall time {w:.0f} s", flush=True)
    compare(a.mesh, a.order, out, tag, obs, cmd, not a.no_charts)


if __name__ == "__main__":
    main()
