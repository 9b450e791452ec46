#!/usr/bin/env python3
"""Side-by-side comparison of lahar, ANUGA and GeoClaw on the same 2D dam break.

Problem (the baseline of issue 6): channel 100 m x 20 m, depth 1 m for x < 50 m and 0.1 m
beyond, flat frictionless bed, walls on all four sides, 5 s simulated. The exact solution
is Stoker's (rarefaction + shock; no wave reaches the ends by t = 5 s): `stoker_depth`
below is an independent Python copy of lahar::exact::riemann::dam_break for this case.

Each code prints: wall time of the solve (median of --repeats runs), CPU time of that run,
steps, cell-updates/s (cells x steps / wall s, the definition of issue 6) and the L1 depth
error (1/|Omega|) sum |T| |h - h_Stoker(centroid)|.

* lahar: `lahar bench --kernels run --mesh FILE --t-end 5` (the release binary of this
  repository, built with `cargo build --release` if missing), orders 1 and 2, default
  scheme (HLL, Venkatakrishnan, CFL 0.9).
* ANUGA (PyPI `anuga`): **the same triangulation** (the gmsh file lahar reads, passed as
  points and triangles), flow algorithms DE0 (first order, Euler) and DE1 (second order,
  RK2), reflective boundaries, OMP_NUM_THREADS = threads.
* GeoClaw (PyPI `clawpack`; the Fortran sources come from its sdist; needs gfortran):
  uniform Cartesian grid of about the same cell count (mx = 5 my), one AMR level (no
  refinement), wall boundaries, second order (MC limiter, transverse corrections) and
  first order, CFL 0.9, compiled with -O2 -fopenmp, OMP_NUM_THREADS = threads. Times and
  cell updates are GeoClaw's own (timing.txt: integration wall and CPU time, total cell
  updates, retaken steps included); steps = cell updates / cells.

Meshes: gmsh Frontal-Delaunay triangulations of the rectangle with uniform target size
giving about --sizes triangles, written to SCRATCH/meshes/dam_N.msh (MSH 4.1).

Everything installed goes into --scratch (default /tmp/lahar_compare): a virtualenv
(created with access to the system site packages so gmsh/numpy are reused), the clawpack
sdist and its GeoClaw build. gfortran is installed with apt-get when missing and running
as root.

Usage (from the repository root):
    python3 tools/compare_codes.py                       # 10k and 50k cells, 1 and 2 threads
    python3 tools/compare_codes.py --sizes 10000 --threads 1 --repeats 5 --json out.json
    python3 tools/compare_codes.py --codes lahar,anuga   # skip GeoClaw
The JSON (list of rows) feeds tools/work_precision.py.
"""

import argparse
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
G = 9.81
H_L, H_R, X0, T_END = 1.0, 0.1, 50.0, 5.0
LX, LY = 100.0, 20.0


# ---------------------------------------------------------------- exact solution
def stoker_middle(h_l=H_L, h_r=H_R, g=G):
    """Middle state (h_m, u_m) of the wet dam break: the left rarefaction's
    u_m = 2 (c_l - c_m) meets the right shock's u_m = (h_m - h_r) sqrt(g (h_m + h_r) / (2 h_m h_r))."""
    def f(h):
        rare = 2.0 * (math.sqrt(g * h_l) - math.sqrt(g * h))
        shock = (h - h_r) * math.sqrt(0.5 * g * (h + h_r) / (h * h_r))
        return rare - shock
    lo, hi = h_r, h_l
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if f(mid) > 0.0:
            lo = mid
        else:
            hi = mid
    h_m = 0.5 * (lo + hi)
    return h_m, 2.0 * (math.sqrt(g * h_l) - math.sqrt(g * h_m))


def stoker_depth(x, t, h_l=H_L, h_r=H_R, x0=X0, g=G):
    """Exact depth of the dam break at positions x (numpy array) and time t > 0."""
    import numpy as np
    h_m, u_m = stoker_middle(h_l, h_r, g)
    c_l, c_m = math.sqrt(g * h_l), math.sqrt(g * h_m)
    s = h_m * u_m / (h_m - h_r)  # shock speed (mass balance)
    xi = (np.asarray(x, dtype=float) - x0) / t
    fan = (2.0 * c_l - xi) ** 2 / (9.0 * g)
    return np.where(xi < -c_l, h_l, np.where(xi < u_m - c_m, fan, np.where(xi < s, h_m, h_r)))


def self_check():
    """Stoker's middle state for 1 m | 0.1 m: h_m = 0.3961748168 m, the value lahar's
    lib::exact::riemann gives (checked by the unit test bench::tests in src/bench.rs)."""
    h_m, u_m = stoker_middle()
    assert abs(h_m - 0.3961748168) < 1e-9, h_m
    c_m = math.sqrt(G * h_m)
    assert abs(u_m - 2 * (math.sqrt(G) - c_m)) < 1e-12


# ---------------------------------------------------------------- environment
def venv_python(scratch):
    return os.path.join(scratch, "venv", "bin", "python")


def ensure_venv(scratch, codes):
    """Create the virtualenv and install what the chosen codes need; return its python."""
    py = venv_python(scratch)
    if not os.path.exists(py):
        os.makedirs(scratch, exist_ok=True)
        subprocess.run([sys.executable, "-m", "venv", "--system-site-packages",
                        os.path.join(scratch, "venv")], check=True)
    need = ["numpy", "meshio", "gmsh"]
    if "anuga" in codes:
        need.append("anuga")
    if "geoclaw" in codes:
        need.append("clawpack")
    missing = []
    for pkg in need:
        r = subprocess.run([py, "-c", f"import {pkg}"], capture_output=True)
        if r.returncode != 0:
            missing.append(pkg)
    if missing:
        print(f"installing into {scratch}/venv: {' '.join(missing)}", flush=True)
        subprocess.run([py, "-m", "pip", "install", "-q"] + missing, check=True)
    return py


def ensure_gfortran():
    if shutil.which("gfortran"):
        return True
    if os.geteuid() == 0 and shutil.which("apt-get"):
        print("installing gfortran (apt-get)", flush=True)
        subprocess.run(["apt-get", "update", "-qq"], check=False)
        subprocess.run(["apt-get", "install", "-y", "-qq", "gfortran"], check=False)
    return shutil.which("gfortran") is not None


def ensure_claw_source(scratch, py):
    """The clawpack source tree (Fortran GeoClaw) from the PyPI sdist of the installed version."""
    ver = subprocess.run([py, "-c", "import clawpack, importlib.metadata as m; print(m.version('clawpack'))"],
                         capture_output=True, text=True, check=True).stdout.strip()
    src = os.path.join(scratch, "claw_src", f"clawpack-{ver}")
    if os.path.isdir(os.path.join(src, "geoclaw", "src")):
        return src
    sdist = os.path.join(scratch, "sdist")
    tarball = os.path.join(sdist, f"clawpack-{ver}.tar.gz")
    if not os.path.exists(tarball):
        print(f"downloading the clawpack {ver} sdist (pip download; its metadata step takes minutes)", flush=True)
        subprocess.run([py, "-m", "pip", "download", "--no-binary", "clawpack", "--no-deps",
                        f"clawpack=={ver}", "-d", sdist], check=True)
    os.makedirs(os.path.join(scratch, "claw_src"), exist_ok=True)
    subprocess.run(["tar", "xzf", tarball, "-C", os.path.join(scratch, "claw_src")], check=True)
    return src


def lahar_binary():
    exe = os.path.join(ROOT, "target", "release", "lahar")
    if not os.path.exists(exe):
        subprocess.run(["cargo", "build", "--release"], cwd=ROOT, check=True)
    return exe


# ---------------------------------------------------------------- meshes
def make_mesh(py, scratch, cells):
    """gmsh Frontal-Delaunay mesh of the channel with about `cells` triangles, all sides "walls"."""
    out = os.path.join(scratch, "meshes", f"dam_{cells}.msh")
    if os.path.exists(out):
        return out
    os.makedirs(os.path.dirname(out), exist_ok=True)
    # equilateral triangles of area LX*LY/cells
    size = math.sqrt(4.0 * LX * LY / (math.sqrt(3.0) * cells))
    code = f"""
import gmsh
gmsh.initialize()
gmsh.option.setNumber("General.Terminal", 0)
gmsh.option.setNumber("General.NumThreads", 1)
gmsh.option.setNumber("Mesh.Algorithm", 6)
gmsh.option.setNumber("Mesh.RandomSeed", 1)
gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
gmsh.option.setNumber("Mesh.Binary", 1)
gmsh.option.setNumber("Mesh.SaveAll", 0)
geo = gmsh.model.geo
h = {size!r}
p = [geo.addPoint(x, y, 0, h) for x, y in [(0, 0), ({LX}, 0), ({LX}, {LY}), (0, {LY})]]
l = [geo.addLine(p[i], p[(i + 1) % 4]) for i in range(4)]
s = geo.addPlaneSurface([geo.addCurveLoop(l)])
geo.synchronize()
gmsh.model.addPhysicalGroup(1, l, name="walls")
gmsh.model.addPhysicalGroup(2, [s], name="domain")
gmsh.model.mesh.generate(2)
gmsh.write({out!r})
gmsh.finalize()
"""
    subprocess.run([py, "-c", code], check=True)
    return out


def read_mesh(path):
    import meshio
    import numpy as np
    m = meshio.read(path)
    tris = np.vstack([c.data for c in m.cells if c.type == "triangle"])
    pts = m.points[:, :2].astype(float)
    # drop unused nodes (gmsh keeps geometry points)
    used = np.unique(tris)
    remap = -np.ones(len(pts), dtype=int)
    remap[used] = np.arange(len(used))
    return pts[used], remap[tris]


# ---------------------------------------------------------------- lahar
# lahar's paired parallel efficiency (`lahar bench --efficiency`), one dict per scheme and size
PAIRED = []


def paired_efficiency(text):
    """The rows of the paired table of `lahar bench --efficiency`: each a median over its
    samples of the efficiency, of the host's capacity (two independent single-thread runs
    at once) and of their ratio (see `lahar bench --help`)."""
    out, inside = [], False
    for line in text.splitlines():
        if line.startswith("Parallel efficiency in pairs"):
            inside = True
        elif inside and line.startswith("| run |"):
            c = [x.strip() for x in line.strip().strip("|").split("|")]
            pc = lambda x: float(x.rstrip(" %")) / 100
            order = 1 if c[2] == "1" else 2
            step = None if order == 1 else ("hancock" if "hancock" in c[2] else "runge-kutta")
            out.append(dict(cells=int(c[1]), order=order, stepping=step, threads=int(c[3]),
                            efficiency=pc(c[4]), efficiency_range=c[5], capacity=pc(c[6]),
                            capacity_range=c[7], relative=pc(c[8])))
    return out


def run_lahar(mesh, orders, threads, repeats, stepping="runge-kutta"):
    exe = lahar_binary()
    csv = mesh + ".lahar.csv"
    cmd = [exe, "bench", "--mesh", mesh, "--kernels", "run", "--case", "dam-break",
           "--t-end", str(T_END), "--orders", ",".join(map(str, orders)),
           "--threads", ",".join(map(str, threads)), "--repeats", str(repeats),
           "--stepping", stepping, "--no-bandwidth", "--csv", csv]
    if 1 in threads and any(t > 1 for t in threads):
        cmd.append("--efficiency")
    text = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    PAIRED.extend(paired_efficiency(text))
    rows = []
    with open(csv) as f:
        head = f.readline().strip().split(",")
        for line in f:
            r = dict(zip(head, line.strip().split(",")))
            name = f"order {r['order']} ({r['flux']}, {r['limiter']}"
            if r["order"] == "2" and r.get("stepping") == "hancock":
                name += ", hancock"
            rows.append(dict(code="lahar", scheme=name + ")",
                             order=int(r["order"]), cells=int(r["cells"]), threads=int(r["threads"]),
                             wall_s=float(r["median_s"]), cpu_s=float(r["cpu_s"]) if r["cpu_s"] else None,
                             steps=int(r["steps"]), l1=float(r["l1"])))
    return rows


# ---------------------------------------------------------------- ANUGA
def dam_break_cell_averages(pts, tris):
    """Exact cell averages of the initial depth H_L | H_R (dam at x = X0): a triangle cut by
    the dam holds its share of each side — the finite-volume initial data lahar's bench uses
    (lahar::bench::area_fraction_left_of), so every code starts from the same state."""
    import numpy as np

    def area(poly):
        return 0.5 * abs(sum(p[0] * q[1] - q[0] * p[1] for p, q in zip(poly, poly[1:] + poly[:1])))

    h = np.empty(len(tris))
    for i, t in enumerate(tris):
        tri = [tuple(pts[k]) for k in t]
        kept = []
        for a, b in zip(tri, tri[1:] + tri[:1]):
            if a[0] < X0:
                kept.append(a)
            if (a[0] < X0) != (b[0] < X0):
                s = (X0 - a[0]) / (b[0] - a[0])
                kept.append((X0, a[1] + s * (b[1] - a[1])))
        left = area(kept) / area(tri) if len(kept) >= 3 else 0.0
        h[i] = H_R + (H_L - H_R) * min(max(left, 0.0), 1.0)
    return h


def anuga_set_dam_break(domain, pts, tris):
    """Flat bed, no friction, the exact cell averages of the dam break as ANUGA's centroid
    stage (ANUGA keeps the triangles in the order given)."""
    domain.set_quantity("elevation", 0.0)
    domain.set_quantity("friction", 0.0)
    domain.set_quantity("stage", dam_break_cell_averages(pts, tris), location="centroids")


def anuga_worker(mesh, algorithm, threads):
    """One ANUGA run (in its own process, so OMP_NUM_THREADS applies); prints a JSON row."""
    import numpy as np
    import anuga
    pts, tris = read_mesh(mesh)
    domain = anuga.Domain(pts, tris)  # boundary edges are tagged "exterior"
    domain.set_flow_algorithm(algorithm)
    try:
        anuga.set_omp_num_threads(threads, verbose=False)
    except Exception:
        pass
    domain.set_name("dam_anuga")
    domain.set_datadir(os.path.dirname(mesh))
    domain.set_store(False)
    anuga_set_dam_break(domain, pts, tris)
    domain.set_boundary({tag: anuga.Reflective_boundary(domain) for tag in domain.get_boundary_tags()})
    steps = 0
    w0, c0 = time.perf_counter(), time.process_time()
    for _ in domain.evolve(yieldstep=T_END, finaltime=T_END):
        steps = domain.number_of_steps
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    h = domain.quantities["stage"].centroid_values - domain.quantities["elevation"].centroid_values
    xc = domain.centroid_coordinates[:, 0] + domain.geo_reference.get_xllcorner()
    area = domain.areas
    l1 = float(np.sum(area * np.abs(h - stoker_depth(xc, T_END))) / np.sum(area))
    print(json.dumps(dict(code="anuga", scheme=algorithm, order=1 if algorithm == "DE0" else 2,
                          cells=int(len(tris)), threads=threads, wall_s=wall, cpu_s=cpu,
                          steps=int(steps), l1=l1)))


def run_anuga(py, mesh, algorithms, threads, repeats):
    rows = []
    for alg in algorithms:
        for t in threads:
            runs = []
            for _ in range(repeats):
                env = dict(os.environ, OMP_NUM_THREADS=str(t))
                out = subprocess.run([py, __file__, "--anuga-worker", mesh, alg, str(t)],
                                     env=env, capture_output=True, text=True)
                if out.returncode != 0:
                    print(out.stderr[-2000:], file=sys.stderr)
                    raise SystemExit(f"ANUGA {alg} failed on {mesh}")
                runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
            rows.append(median_row(runs))
    return rows


# ---------------------------------------------------------------- GeoClaw
GEOCLAW_MAKEFILE = """
CLAWMAKE = $(CLAW)/clawutil/src/Makefile.common
CLAW_PKG = geoclaw
EXE = xgeoclaw
SETRUN_FILE = setrun.py
OUTDIR = _output
FFLAGS = -O2 -fopenmp
GEOLIB = $(CLAW)/geoclaw/src/2d/shallow
include $(GEOLIB)/Makefile.geoclaw
MODULES =
SOURCES = ./qinit.f90 $(CLAW)/riemann/src/rpn2_geoclaw.f $(CLAW)/riemann/src/rpt2_geoclaw.f $(CLAW)/riemann/src/geoclaw_riemann_utils.f
include $(CLAWMAKE)
"""

GEOCLAW_QINIT = """
! dam break: depth 1 m for x < 50 m, 0.1 m beyond, at rest (flat bed at 0)
subroutine qinit(meqn,mbc,mx,my,xlower,ylower,dx,dy,q,maux,aux)
    implicit none
    integer, intent(in) :: meqn,mbc,mx,my,maux
    real(kind=8), intent(in) :: xlower,ylower,dx,dy
    real(kind=8), intent(inout) :: q(meqn,1-mbc:mx+mbc,1-mbc:my+mbc)
    real(kind=8), intent(inout) :: aux(maux,1-mbc:mx+mbc,1-mbc:my+mbc)
    integer :: i,j
    real(kind=8) :: x
    do i=1-mbc,mx+mbc
        x = xlower + (i - 0.5d0)*dx
        do j=1-mbc,my+mbc
            if (x < 50.d0) then
                q(1,i,j) = 1.d0
            else
                q(1,i,j) = 0.1d0
            endif
            q(2,i,j) = 0.d0
            q(3,i,j) = 0.d0
        enddo
    enddo
end subroutine qinit
"""

GEOCLAW_SETRUN = """
import numpy as np
from clawpack.clawutil import data
from clawpack.geoclaw import topotools

def setrun(claw_pkg='geoclaw'):
    rundata = data.ClawRunData(claw_pkg, 2)
    geo = rundata.geo_data
    geo.gravity = 9.81
    geo.coordinate_system = 1
    geo.sea_level = 0.0
    geo.dry_tolerance = 1e-6
    geo.friction_forcing = False
    geo.manning_coefficient = 0.0
    rundata.topo_data.topofiles.append([3, 'flat.tt3'])
    c = rundata.clawdata
    c.lower[0], c.upper[0], c.lower[1], c.upper[1] = 0.0, {lx}, 0.0, {ly}
    c.num_cells[0], c.num_cells[1] = {mx}, {my}
    c.num_eqn, c.num_aux, c.capa_index = 3, 1, 0
    c.t0 = 0.0
    c.output_style = 1
    c.num_output_times = 1
    c.tfinal = {tend}
    c.output_t0 = False
    c.output_format = 'ascii'
    c.output_q_components = 'all'
    c.output_aux_components = 'none'
    c.verbosity = 1
    c.dt_variable = True
    c.dt_initial = 1e-4
    c.dt_max = 1e99
    c.cfl_desired = 0.9
    c.cfl_max = 1.0
    c.steps_max = 1000000
    c.order = {order}
    c.dimensional_split = 'unsplit'
    c.transverse_waves = {transverse}
    c.num_waves = 3
    c.limiter = ['mc', 'mc', 'mc']
    c.use_fwaves = True
    c.source_split = 'godunov'
    c.num_ghost = 2
    c.bc_lower[0] = c.bc_upper[0] = c.bc_lower[1] = c.bc_upper[1] = 'wall'
    c.checkpt_style = 0
    a = rundata.amrdata
    a.amr_levels_max = 1
    a.refinement_ratios_x = a.refinement_ratios_y = a.refinement_ratios_t = [2]
    a.aux_type = ['center']
    a.flag_richardson = False
    a.flag2refine = False
    rundata.refinement_data.variable_dt_refinement_ratios = True
    rundata.qinit_data.qinit_type = 0
    return rundata

if __name__ == '__main__':
    topo = topotools.Topography()
    x = np.linspace(-10.0, {lx} + 10.0, 13)
    y = np.linspace(-10.0, {ly} + 10.0, 5)
    topo.x, topo.y = x, y
    topo.Z = np.zeros((len(y), len(x)))
    topo.write('flat.tt3', topo_type=3)
    setrun().write()
"""


def build_geoclaw(py, scratch):
    claw = ensure_claw_source(scratch, py)
    bdir = os.path.join(scratch, "geoclaw_build")
    exe = os.path.join(bdir, "xgeoclaw")
    if os.path.exists(exe):
        return exe, claw
    os.makedirs(bdir, exist_ok=True)
    with open(os.path.join(bdir, "Makefile"), "w") as f:
        f.write(GEOCLAW_MAKEFILE)
    with open(os.path.join(bdir, "qinit.f90"), "w") as f:
        f.write(GEOCLAW_QINIT)
    env = dict(os.environ, CLAW=claw, CLAW_PYTHON=py, FC="gfortran")
    print("compiling GeoClaw (make .exe)", flush=True)
    subprocess.run(["make", ".exe"], cwd=bdir, env=env, check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return exe, claw


def geoclaw_grid(cells):
    my = max(2, round(math.sqrt(cells / 5.0)))
    return 5 * my, my


def run_geoclaw(py, scratch, cells, orders, threads, repeats):
    import numpy as np
    exe, claw = build_geoclaw(py, scratch)
    mx, my = geoclaw_grid(cells)
    rows = []
    for order in orders:
        rdir = os.path.join(scratch, f"geoclaw_run_{mx}x{my}_o{order}")
        os.makedirs(rdir, exist_ok=True)
        with open(os.path.join(rdir, "setrun.py"), "w") as f:
            f.write(GEOCLAW_SETRUN.format(lx=LX, ly=LY, mx=mx, my=my, tend=T_END, order=order,
                                          transverse=2 if order == 2 else 0))
        subprocess.run([py, "setrun.py"], cwd=rdir, check=True, env=dict(os.environ, CLAW=claw))
        for t in threads:
            runs = []
            for _ in range(repeats):
                env = dict(os.environ, OMP_NUM_THREADS=str(t))
                out = subprocess.run([exe], cwd=rdir, env=env, capture_output=True, text=True)
                if out.returncode != 0:
                    print(out.stdout[-2000:], out.stderr[-2000:], file=sys.stderr)
                    raise SystemExit("GeoClaw failed")
                wall, cpu, updates = read_geoclaw_timing(os.path.join(rdir, "timing.txt"))
                xc, h = read_geoclaw_q(os.path.join(rdir, "fort.q0001"))
                l1 = float(np.mean(np.abs(h - stoker_depth(xc, T_END))))
                # steps from GeoClaw's own count of cell updates (retaken steps included)
                runs.append(dict(code="geoclaw", scheme=f"order {order}" + (" (MC, transverse)" if order == 2 else ""),
                                 order=order, cells=mx * my, threads=t, wall_s=wall, cpu_s=cpu,
                                 steps=round(updates / (mx * my)), l1=l1))
            rows.append(median_row(runs))
    return rows


def read_geoclaw_q(path):
    """Cell-centre x and depth h of every cell of an ASCII fort.q file (all grids of level 1)."""
    import numpy as np
    xs, hs = [], []
    with open(path) as f:
        lines = f.read().splitlines()
    i = 0
    while i < len(lines):
        if lines[i].strip().endswith("grid_number"):
            mx = int(lines[i + 2].split()[0])
            my = int(lines[i + 3].split()[0])
            xlow = float(lines[i + 4].split()[0].replace("D", "E"))
            dx = float(lines[i + 6].split()[0].replace("D", "E"))
            i += 8
            vals = []
            while len(vals) < mx * my and i < len(lines):
                parts = lines[i].split()
                if len(parts) == 4:
                    vals.append(float(parts[0].replace("D", "E")))
                i += 1
            xc = xlow + (np.arange(mx) + 0.5) * dx
            xs.append(np.tile(xc, my))
            hs.append(np.array(vals))
        else:
            i += 1
    return np.concatenate(xs), np.concatenate(hs)


def read_geoclaw_timing(path):
    """(wall s, CPU s, cell updates) of the integration, from GeoClaw's timing.txt."""
    with open(path) as f:
        for line in f:
            parts = line.split()
            if parts and parts[0] == "total" and len(parts) == 4:
                return float(parts[1]), float(parts[2]), float(parts[3].replace("D", "E"))
    raise SystemExit(f"no timing in {path}")


# ---------------------------------------------------------------- table
def median_row(runs):
    runs = sorted(runs, key=lambda r: r["wall_s"])
    r = dict(runs[len(runs) // 2])
    r["wall_min_s"], r["wall_max_s"] = runs[0]["wall_s"], runs[-1]["wall_s"]
    r["repeats"] = len(runs)
    return r


def print_table(rows):
    print("| code | scheme | cells | threads | wall s (median) | CPU s | steps | cell-updates/s | per CPU-s | L1(h) m |")
    print("|:--|:--|--:|--:|--:|--:|--:|--:|--:|--:|")
    for r in rows:
        cu = r["cells"] * r["steps"]
        cpu = r.get("cpu_s")
        print(f"| {r['code']} | {r['scheme']} | {r['cells']} | {r['threads']} | {r['wall_s']:.3f} | "
              f"{cpu:.3f} | {r['steps']} | {cu / r['wall_s']:.3e} | {cu / cpu if cpu else float('nan'):.3e} | {r['l1']:.3e} |"
              if cpu else
              f"| {r['code']} | {r['scheme']} | {r['cells']} | {r['threads']} | {r['wall_s']:.3f} | – | "
              f"{r['steps']} | {cu / r['wall_s']:.3e} | – | {r['l1']:.3e} |")


def main():
    if len(sys.argv) > 1 and sys.argv[1] == "--anuga-worker":
        anuga_worker(sys.argv[2], sys.argv[3], int(sys.argv[4]))
        return
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scratch", default="/tmp/lahar_compare")
    ap.add_argument("--sizes", default="10000,50000", help="approximate cell counts")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--codes", default="lahar,anuga,geoclaw")
    ap.add_argument("--orders", default="1,2")
    ap.add_argument("--stepping", default="runge-kutta,hancock",
                    help="lahar's second-order time stepping(s): runge-kutta, hancock")
    ap.add_argument("--json", help="write all rows to this JSON file")
    a = ap.parse_args()
    self_check()
    codes = a.codes.split(",")
    sizes = [int(s) for s in a.sizes.split(",")]
    threads = [int(t) for t in a.threads.split(",")]
    orders = [int(o) for o in a.orders.split(",")]
    scratch = os.path.abspath(a.scratch)
    # GeoClaw's pip build needs the Fortran compiler: install it before the virtualenv
    if "geoclaw" in codes and not ensure_gfortran():
        print("gfortran not found: GeoClaw skipped", file=sys.stderr)
        codes.remove("geoclaw")
    py = ensure_venv(scratch, codes)
    load0 = os.getloadavg()
    rows = []
    for n in sizes:
        mesh = make_mesh(py, scratch, n)
        if "lahar" in codes:
            rows += run_lahar(mesh, orders, threads, a.repeats, a.stepping)
        if "anuga" in codes:
            rows += run_anuga(py, mesh, [("DE0", "DE1")[o - 1] for o in orders], threads, a.repeats)
        if "geoclaw" in codes:
            rows += run_geoclaw(py, scratch, n, orders, threads, a.repeats)
    load1 = os.getloadavg()
    print(f"dam break 100 m x 20 m, 1 m | 0.1 m, {T_END} s, walls; median of {a.repeats} runs; "
          f"load average {load0[0]:.1f} at start, {load1[0]:.1f} at end on {os.cpu_count()} cores")
    print_table(rows)
    if PAIRED:
        print()
        print(f"lahar's parallel efficiency in pairs (`lahar bench --efficiency`, whole runs): medians over "
              f"{a.repeats} samples, each a 1-thread run, a T-thread run and T independent single-thread "
              f"runs at once (the host's capacity)")
        print("| cells | scheme | threads | efficiency | min – max | host capacity | min – max | efficiency / capacity |")
        print("|--:|:--|--:|--:|:--|--:|:--|--:|")
        seen = set()
        for p in PAIRED:
            key = (p["cells"], p["order"], p["stepping"], p["threads"])
            if key in seen:
                continue
            seen.add(key)
            scheme = "order 1" if p["order"] == 1 else f"order 2 {p['stepping']}"
            print(f"| {p['cells']} | {scheme} | {p['threads']} | {100 * p['efficiency']:.0f} % | "
                  f"{p['efficiency_range']} | {100 * p['capacity']:.0f} % | {p['capacity_range']} | "
                  f"{100 * p['relative']:.0f} % |")
    if a.json:
        with open(a.json + ".tmp", "w") as f:
            json.dump(dict(load=[load0, load1], rows=rows, lahar_paired_efficiency=PAIRED), f, indent=1)
        os.replace(a.json + ".tmp", a.json)


if __name__ == "__main__":
    main()
