#!/usr/bin/env python3
"""Work-precision charts: L1 depth error against CPU time, for mesh-refinement series.

One curve per scheme option of lahar (flux hll / rusanov / hllc, order 1 / 2, limiter
venkatakrishnan / barth-jespersen, second-order time stepping runge-kutta / hancock) and per code (ANUGA DE0 / DE1 on the same triangulations,
GeoClaw order 1 / 2 on Cartesian grids of about the same cell counts), single thread.

Cases:
* stoker  — the dam break of tools/compare_codes.py (100 m x 20 m, 1 m | 0.1 m, 5 s,
  walls), gmsh meshes of --stoker-sizes triangles (1.25k–80k, ratio ≈ √2: the
  frontal meshes' errors are not smooth in the size, a dense series reads the curves fairly);
  every code starts from the exact cell averages of the step; exact: Stoker.
* thacker — Thacker's planar oscillation in the paraboloid (SWASHES values a = 1 m,
  h0 = 0.1 m, eta = 0.5 m, L = 4 m), one period, walls, on meshes/thacker_{0.1,0.05,0.025}.msh
  (lahar and ANUGA; GeoClaw is not run on this case); exact: Thacker (1981).

CPU time: lahar's `bench` CPU seconds of the run (the time loop: the solver is built before
the clock starts, as ANUGA's Domain is before `evolve`), ANUGA's process CPU time of `evolve`, GeoClaw's integration CPU time (timing.txt). lahar and ANUGA
runs are repeated in fresh processes, --repeats times or until --repeat-budget seconds of
measured CPU time are spent on that run (at least once), and the median is charted: the
same rule for both codes (runs of 10–50 ms vary by tens of per cent between processes on a
virtual machine). The error is (1/|Omega|) sum |T| |h - h_exact(centroid)| for every code.

Writes docs/img/work_precision_{stoker,thacker}.{png,svg} and the numbers to
docs/data/work_precision.json (re-plot without re-running: --plot-only).

Usage (from the repository root; installs ANUGA/GeoClaw like compare_codes.py):
    python3 tools/work_precision.py                  # both cases, all codes
    python3 tools/work_precision.py --codes lahar    # lahar curves only (fast)
    python3 tools/work_precision.py --plot-only      # redraw from the JSON
    python3 tools/work_precision.py --codes lahar --lahar-options "2 hll venkatakrishnan hancock" --keep
                                                     # one lahar curve, keeping the other rows
"""

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import compare_codes as cc  # noqa: E402

ROOT = cc.ROOT
G = 9.81

# Thacker planar oscillation (SWASHES 4.2.2), same formulas as lahar::exact::thacker
TH_A, TH_H0, TH_ETA, TH_L = 1.0, 0.1, 0.5, 4.0
TH_OMEGA = math.sqrt(2.0 * G * TH_H0) / TH_A
TH_PERIOD = 2.0 * math.pi / TH_OMEGA


def th_bed(x, y):
    X, Y = x - 0.5 * TH_L, y - 0.5 * TH_L
    return -TH_H0 * (1.0 - (X * X + Y * Y) / (TH_A * TH_A))


def th_depth(x, y, t):
    import numpy as np
    X, Y = x - 0.5 * TH_L, y - 0.5 * TH_L
    h = TH_ETA * TH_H0 / TH_A**2 * (2 * X * np.cos(TH_OMEGA * t) + 2 * Y * np.sin(TH_OMEGA * t) - TH_ETA) - th_bed(x, y)
    return np.maximum(h, 0.0)


def th_velocity(t):
    return -TH_ETA * TH_OMEGA * math.sin(TH_OMEGA * t), TH_ETA * TH_OMEGA * math.cos(TH_OMEGA * t)


# (order, flux, limiter, stepping of the second order, cfl)
LAHAR_OPTIONS = [
    (1, "hll", "venkatakrishnan", "runge-kutta", 0.9),
    (1, "rusanov", "venkatakrishnan", "runge-kutta", 0.9),
    (1, "hllc", "venkatakrishnan", "runge-kutta", 0.9),
    (2, "hll", "venkatakrishnan", "runge-kutta", 0.9),
    (2, "rusanov", "venkatakrishnan", "runge-kutta", 0.9),
    (2, "hllc", "venkatakrishnan", "runge-kutta", 0.9),
    (2, "hll", "barth-jespersen", "runge-kutta", 0.9),
    (2, "hll", "venkatakrishnan", "hancock", 0.9),
    (2, "hll", "venkatakrishnan", "runge-kutta", 1.8),
    (2, "hll", "barth-jespersen", "runge-kutta", 1.8),
    (2, "hll", "barth-jespersen", "hancock", 1.8),
]


def cpu_model():
    """The CPU's model name and family (/proc/cpuinfo), for the JSON's metadata."""
    info = {}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                k, _, v = line.partition(":")
                info.setdefault(k.strip(), v.strip())
    except OSError:
        return "unknown CPU"
    return f"{info.get('model name', 'unknown CPU')} (family {info.get('cpu family', '?')})"


def label(r):
    if r["code"] == "lahar":
        if r["order"] == 1:
            return f"lahar o1 {r['flux']}"
        name = f"lahar o2 {r['flux']} {'VK' if r['limiter'] == 'venkatakrishnan' else 'BJ'}"
        if r.get("stepping", "runge-kutta") == "hancock":
            name += " hancock"
        if r.get("cfl", 0.9) != 0.9:
            name += f" cfl {r['cfl']:g}"
        return name
    return f"{r['code']} {r['scheme']}"


REPEATS = dict(count=5, budget_s=20.0)


def repeated(run_once):
    """Run `run_once()` (a dict with cpu_s) in fresh processes REPEATS['count'] times or until
    REPEATS['budget_s'] CPU seconds are spent (at least once); the run with the median CPU time
    (the lower median for an even count), with the count and the spread."""
    runs, spent = [], 0.0
    while len(runs) < REPEATS["count"] and (not runs or spent < REPEATS["budget_s"]):
        r = run_once()
        runs.append(r)
        spent += r["cpu_s"]
    runs.sort(key=lambda r: r["cpu_s"])
    med = dict(runs[(len(runs) - 1) // 2])
    med.update(runs=len(runs), cpu_min_s=runs[0]["cpu_s"], cpu_max_s=runs[-1]["cpu_s"])
    return med


def run_lahar(case, mesh, order, flux, limiter, stepping="runge-kutta", cfl=0.9):
    return repeated(lambda: run_lahar_once(case, mesh, order, flux, limiter, stepping, cfl))


def run_lahar_once(case, mesh, order, flux, limiter, stepping, cfl):
    exe = cc.lahar_binary()
    with tempfile.TemporaryDirectory() as tmp:
        csv = os.path.join(tmp, "row.csv")
        cmd = [exe, "bench", "--mesh", mesh, "--kernels", "run", "--case", case,
               "--orders", str(order), "--flux", flux, "--limiter", limiter, "--threads", "1",
               "--stepping", stepping, "--cfl", str(cfl), "--repeats", "1", "--no-bandwidth",
               "--csv", csv]
        if case == "dam-break":
            cmd += ["--t-end", str(cc.T_END)]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        with open(csv) as f:
            head = f.readline().strip().split(",")
            r = dict(zip(head, f.readline().strip().split(",")))
    return dict(code="lahar", order=order, flux=flux, limiter=limiter, stepping=stepping, cfl=cfl,
                cells=int(r["cells"]),
                steps=int(r["steps"]), wall_s=float(r["median_s"]),
                cpu_s=float(r["cpu_s"]) if r["cpu_s"] else float(r["median_s"]), l1=float(r["l1"]))


def anuga_worker(case, mesh, algorithm):
    import numpy as np
    import anuga
    pts, tris = cc.read_mesh(mesh)
    domain = anuga.Domain(pts, tris)
    domain.set_flow_algorithm(algorithm)
    try:
        anuga.set_omp_num_threads(1, verbose=False)
    except Exception:
        pass
    domain.set_name("wp_anuga")
    domain.set_datadir(os.path.dirname(mesh))
    domain.set_store(False)
    domain.set_quantity("friction", 0.0)
    if case == "dam-break":
        t_end = cc.T_END
        cc.anuga_set_dam_break(domain, pts, tris)
    else:
        t_end = TH_PERIOD
        u0, v0 = th_velocity(0.0)
        domain.set_quantity("elevation", th_bed)
        domain.set_quantity("stage", lambda x, y: th_bed(x, y) + th_depth(x, y, 0.0))
        domain.set_quantity("xmomentum", lambda x, y: th_depth(x, y, 0.0) * u0)
        domain.set_quantity("ymomentum", lambda x, y: th_depth(x, y, 0.0) * v0)
    domain.set_boundary({tag: anuga.Reflective_boundary(domain) for tag in domain.get_boundary_tags()})
    steps = 0
    w0, c0 = time.perf_counter(), time.process_time()
    for _ in domain.evolve(yieldstep=t_end, finaltime=t_end):
        steps = domain.number_of_steps
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    h = domain.quantities["stage"].centroid_values - domain.quantities["elevation"].centroid_values
    xy = domain.centroid_coordinates + np.array([domain.geo_reference.get_xllcorner(),
                                                 domain.geo_reference.get_yllcorner()])
    exact = (cc.stoker_depth(xy[:, 0], t_end) if case == "dam-break"
             else th_depth(xy[:, 0], xy[:, 1], t_end))
    area = domain.areas
    l1 = float(np.sum(area * np.abs(h - exact)) / np.sum(area))
    print(json.dumps(dict(code="anuga", scheme=algorithm, order=1 if algorithm == "DE0" else 2,
                          cells=int(len(tris)), steps=int(steps), wall_s=wall, cpu_s=cpu, l1=l1)))


def run_anuga(py, case, mesh, algorithm):
    return repeated(lambda: run_anuga_once(py, case, mesh, algorithm))


def run_anuga_once(py, case, mesh, algorithm):
    env = dict(os.environ, OMP_NUM_THREADS="1")
    out = subprocess.run([py, __file__, "--anuga-worker", case, mesh, algorithm],
                         env=env, capture_output=True, text=True)
    if out.returncode != 0:
        print(out.stderr[-3000:], file=sys.stderr)
        raise SystemExit(f"ANUGA {algorithm} failed on {mesh}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def plot(data, case, title, path_base):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = [r for r in data if r["case"] == case]
    if not rows:
        return
    groups = {}
    for r in rows:
        groups.setdefault(label(r), []).append(r)
    fig, ax = plt.subplots(figsize=(8.5, 6))
    styles = {"lahar o1": ("o", "--"), "lahar o2": ("o", "-"), "anuga": ("s", "-"), "geoclaw": ("^", "-")}
    palette = plt.get_cmap("tab20").colors
    for k_curve, name in enumerate(sorted(groups)):
        pts = sorted(groups[name], key=lambda r: r["cells"])
        key = next(k for k in styles if name.startswith(k))
        marker, ls = styles[key]
        lw = 2.2 if not name.startswith("lahar") or name in ("lahar o2 hll VK", "lahar o1 hll", "lahar o2 hll VK hancock") else 1.2
        if " cfl " in name or "hancock" in name:
            ls = ":" if "hancock" in name else "-."
        ax.loglog([r["cpu_s"] for r in pts], [r["l1"] for r in pts], marker=marker, ls=ls, lw=lw,
                  ms=5, label=name, color=palette[(2 * k_curve + k_curve // 10) % 20])
    ax.set_xlabel("CPU time of the run (s, single thread)")
    ax.set_ylabel("L1 depth error (m)")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    for ext in ("png", "svg"):
        fig.savefig(f"{path_base}.{ext}", dpi=110)
    plt.close(fig)


def time_at_error(pts, target):
    """CPU time at which a refinement series first reaches L1 <= target, interpolated
    log-log between consecutive meshes; None if it never does."""
    pts = sorted(pts, key=lambda r: r["cpu_s"])
    if pts and pts[0]["l1"] <= target:
        return pts[0]["cpu_s"]
    for a, b in zip(pts, pts[1:]):
        if b["l1"] <= target < a["l1"]:
            f = math.log(a["l1"] / target) / math.log(a["l1"] / b["l1"])
            return math.exp(math.log(a["cpu_s"]) + f * math.log(b["cpu_s"] / a["cpu_s"]))
    return None


def print_time_at_error(data, case, targets):
    groups = {}
    for r in data:
        if r["case"] == case:
            groups.setdefault(label(r), []).append(r)
    if not groups:
        return
    print(f"\n{case}: CPU s to reach L1(h) (log-log interpolation between meshes; - : not reached)")
    print("| curve | " + " | ".join(f"{t:.2g} m" for t in targets) + " |")
    print("|:--|" + "--:|" * len(targets))
    for name in sorted(groups):
        cells = [time_at_error(groups[name], t) for t in targets]
        print(f"| {name} | " + " | ".join("-" if c is None else f"{c:.3g}" for c in cells) + " |")


def main():
    if len(sys.argv) > 1 and sys.argv[1] == "--anuga-worker":
        anuga_worker(sys.argv[2], sys.argv[3], sys.argv[4])
        return
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scratch", default="/tmp/lahar_compare")
    ap.add_argument("--codes", default="lahar,anuga,geoclaw")
    ap.add_argument("--cases", default="stoker,thacker")
    ap.add_argument("--stoker-sizes", default="1250,1800,2500,3500,5000,7000,10000,14000,20000,28000,40000,56000,80000")
    ap.add_argument("--json", default=os.path.join(ROOT, "docs", "data", "work_precision.json"))
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "img"))
    ap.add_argument("--plot-only", action="store_true")
    ap.add_argument("--repeats", type=int, default=REPEATS["count"],
                    help="fresh-process runs per lahar / ANUGA point (median charted)")
    ap.add_argument("--repeat-budget", type=float, default=REPEATS["budget_s"],
                    help="stop repeating a point once this many CPU seconds are spent on it")
    ap.add_argument("--keep", action="store_true", help="keep rows of codes not rerun from the JSON")
    ap.add_argument("--lahar-options", default="",
                    help="run only these lahar curves: 'ORDER FLUX LIMITER STEPPING [CFL]' separated by "
                         "commas (default: all of LAHAR_OPTIONS); the other lahar rows of the "
                         "JSON are kept")
    a = ap.parse_args()
    REPEATS.update(count=max(1, a.repeats), budget_s=a.repeat_budget)
    codes = a.codes.split(",")
    cases = a.cases.split(",")
    data = []
    if os.path.exists(a.json):
        with open(a.json) as f:
            old = json.load(f)
        data = old["rows"]
    if not a.plot_only:
        cc.self_check()
        scratch = os.path.abspath(a.scratch)
        # GeoClaw's pip build needs the Fortran compiler: install it before the virtualenv
        if "geoclaw" in codes and not cc.ensure_gfortran():
            codes.remove("geoclaw")
        py = cc.ensure_venv(scratch, codes)
        options = LAHAR_OPTIONS
        if a.lahar_options:
            options = []
            for spec in a.lahar_options.split(","):
                o, fl, lim, stp, *c = spec.split()
                options.append((int(o), fl, lim, stp, float(c[0]) if c else 0.9))
        key = lambda r: (r["order"], r["flux"], r["limiter"], r.get("stepping", "runge-kutta"),
                         r.get("cfl", 0.9))
        # drop the rows that are recomputed
        data = [r for r in data if not (r["code"] in codes and r["case"] in cases
                                        and (r["code"] != "lahar" or key(r) in options))]
        load0 = os.getloadavg()
        if "stoker" in cases:
            for n in [int(s) for s in a.stoker_sizes.split(",")]:
                mesh = cc.make_mesh(py, scratch, n)
                if "lahar" in codes:
                    for o, fl, lim, stp, cfl in options:
                        data.append(dict(run_lahar("dam-break", mesh, o, fl, lim, stp, cfl),
                                         case="stoker"))
                if "anuga" in codes:
                    for alg in ("DE0", "DE1"):
                        data.append(dict(run_anuga(py, "dam-break", mesh, alg), case="stoker"))
                if "geoclaw" in codes:
                    for r in cc.run_geoclaw(py, scratch, n, [1, 2], [1], 1):
                        data.append(dict(r, case="stoker"))
                print(f"stoker {n}: done", flush=True)
        if "thacker" in cases:
            for name in ("thacker_0.1.msh", "thacker_0.05.msh", "thacker_0.025.msh"):
                mesh = os.path.join(ROOT, "meshes", name)
                if "lahar" in codes:
                    for o, fl, lim, stp, cfl in options:
                        data.append(dict(run_lahar("thacker", mesh, o, fl, lim, stp, cfl),
                                         case="thacker"))
                if "anuga" in codes:
                    for alg in ("DE0", "DE1"):
                        data.append(dict(run_anuga(py, "thacker", mesh, alg), case="thacker"))
                print(f"thacker {name}: done", flush=True)
        load1 = os.getloadavg()
        os.makedirs(os.path.dirname(a.json), exist_ok=True)
        meta = dict(machine=f"{cpu_model()}, {os.cpu_count()} cores", load_average=[load0[0], load1[0]],
                    repeats=REPEATS["count"], repeat_budget_s=REPEATS["budget_s"],
                    date=time.strftime("%Y-%m-%d %H:%M"))
        with open(a.json + ".tmp", "w") as f:
            json.dump(dict(meta=meta, rows=data), f, indent=1)
        os.replace(a.json + ".tmp", a.json)
    os.makedirs(a.out, exist_ok=True)
    plot(data, "stoker", "Stoker dam break 100 m x 20 m, t = 5 s: L1(h) vs CPU time",
         os.path.join(a.out, "work_precision_stoker"))
    plot(data, "thacker", "Thacker planar oscillation, one period: L1(h) vs CPU time",
         os.path.join(a.out, "work_precision_thacker"))
    for case, targets in (("stoker", [4e-3, 3e-3, 2e-3, 1.5e-3, 1e-3, 7e-4]),
                          ("thacker", [5e-4, 3e-4, 2e-4, 1e-4, 5e-5])):
        print_time_at_error(data, case, targets)
    # table: every run
    for case in cases:
        rows = sorted([r for r in data if r["case"] == case], key=lambda r: (label(r), r["cells"]))
        print(f"\n{case}: | curve | cells | steps | CPU s (median) | runs | min – max | L1(h) |")
        for r in rows:
            spread = (f"{r['cpu_min_s']:.4f} – {r['cpu_max_s']:.4f}" if "cpu_min_s" in r else "–")
            print(f"| {label(r)} | {r['cells']} | {r['steps']} | {r['cpu_s']:.4f} | "
                  f"{r.get('runs', 1)} | {spread} | {r['l1']:.3e} |")


if __name__ == "__main__":
    main()
