#!/usr/bin/env python3
"""Run a Colima debris-flow scene with every member of the hierarchy that applies to it, and
collect the run summaries and the deposit / maximum-thickness maps.

    python3 tools/make_colima_meshes.py                 # the meshes, into out/colima/
    python3 tools/colima_members.py --scene tile5m      # 10^4 m^3 on the 5 m tile
    python3 tools/colima_members.py --scene 60m         # 5x10^5 m^3 on the 60 m grid
    python3 tools/colima_members.py --scene tile5m --no-run   # tables and maps of earlier runs

For scenes/colima/SCENE.toml (kind = "three-velocity") it writes the variants
out/colima/SCENE-MEMBER.toml (only `[model] kind` and the output folder change; the
dry-granular member drops the fluid, rho_f = 0, which the member does itself) and runs
`lahar run` on each (LAHAR_BIN: the binary, default target/release/lahar). The members:
  three-velocity        the full model (4.10)-(4.14)
  two-velocity          k_i -> infinity (§4.3): the advisor's choice for these scenes
  submarine-avalanche   beta -> infinity, Phi = 0: the mixture moves as one, no dilatancy
  dry-granular          rho_f = 0: the same grains with no fluid (for comparison)
two-layer (phi = 1) and shallow-water (phi = 0) do not apply to a saturated mixture.

Prints a Markdown table of the summaries (<name>_summary.toml of each run) and writes PNG maps
docs/img/colima_SCENE_MEMBER.png: the final mixture thickness (deposit) and the maximum flow
thickness over the run, from the UGRID NetCDF output. The maps show the flow only: the DEM is
not drawn (its terms of use are not stated, and nothing derived from ../shared/data is kept in
the repository); pass --hillshade to draw it under the flow for your own use (not for commit).
"""

import argparse
import os
import re
import subprocess
import sys
import time
import tomllib

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MEMBERS = ["three-velocity", "two-velocity", "submarine-avalanche", "dry-granular"]


def variant(scene, member):
    src = os.path.join(ROOT, "scenes", "colima", f"{scene}.toml")
    text = open(src, encoding="utf-8").read()
    out = os.path.join(ROOT, "out", "colima", f"{scene}-{member}")
    text, n1 = re.subn(r'(?m)^kind = ".*"', f'kind = "{member}"', text, count=1)
    text, n2 = re.subn(r'(?m)^dir = ".*"', f'dir = "{out}"', text, count=1)
    # paths relative to the scene folder become absolute (the variant lives in out/colima)
    folder = os.path.dirname(src)
    text = re.sub(
        r'(?m)^file = "(\.\.[^"]*)"',
        lambda m: f'file = "{os.path.normpath(os.path.join(folder, m.group(1)))}"',
        text,
    )
    if (n1, n2) != (1, 1):
        sys.exit(f"colima_members: {src}: cannot find `kind = ...` or `dir = ...`")
    path = os.path.join(ROOT, "out", "colima", f"{scene}-{member}.toml")
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path + ".tmp", "w", encoding="utf-8") as f:
        f.write(text)
    os.replace(path + ".tmp", path)
    return path, out


def run(scene_path):
    exe = os.environ.get("LAHAR_BIN", os.path.join(ROOT, "target", "release", "lahar"))
    t0 = time.time()
    subprocess.run([exe, "run", scene_path, "--quiet"], check=True)
    return time.time() - t0


def read_summary(out, name):
    path = os.path.join(out, f"{name}_summary.toml")
    if not os.path.exists(path):
        return None
    with open(path, "rb") as f:
        return tomllib.load(f)


def read_log_tail(out, name):
    path = os.path.join(out, f"{name}.log")
    steps = wall = None
    if os.path.exists(path):
        for line in open(path, encoding="utf-8"):
            m = re.match(r"done: (\d+) steps .* wall ([0-9.]+) s, ([0-9.e+-]+) cell-updates/s", line)
            if m:
                steps, wall = int(m.group(1)), float(m.group(2))
    return steps, wall


def draw(scene, member, out, name, hillshade, dem_file):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.tri as mtri
    import netCDF4
    import numpy as np

    nc = netCDF4.Dataset(os.path.join(out, f"{name}.nc"))
    x = nc["mesh2d_node_x"][:]
    y = nc["mesh2d_node_y"][:]
    faces = nc["mesh2d_face_nodes"][:]
    start = getattr(nc["mesh2d_face_nodes"], "start_index", 0)
    tri = mtri.Triangulation(x, y, np.asarray(faces) - start)
    h_m = nc["h_m"][-1, :]
    max_depth = nc["max_depth"][:]
    t_end = float(nc["time"][-1])
    nc.close()
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.6), constrained_layout=True)
    sel = np.asarray(max_depth) > 0.01
    xs, ys = np.asarray(tri.x), np.asarray(tri.y)
    cells = np.asarray(tri.triangles)[sel]
    pad = 150.0
    xlim = (xs[cells].min() - pad, xs[cells].max() + pad)
    ylim = (ys[cells].min() - pad, ys[cells].max() + pad)
    for ax, field, title in (
        (axes[0], h_m, f"deposit: mixture thickness h_m at t = {t_end:.0f} s"),
        (axes[1], max_depth, "maximum flow thickness h_m + h_f over the run"),
    ):
        if hillshade and dem_file:
            draw_hillshade(ax, dem_file, xlim, ylim)
        f = np.ma.masked_less_equal(np.asarray(field), 0.01)
        pc = ax.tripcolor(tri, facecolors=f.filled(np.nan), cmap="viridis", shading="flat")
        fig.colorbar(pc, ax=ax, label="m", shrink=0.85)
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.set_aspect("equal")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("UTM 13N easting (m)")
        ax.set_ylabel("northing (m)")
        ax.ticklabel_format(useOffset=False, style="plain")
        ax.tick_params(labelsize=7)
    fig.suptitle(f"Colima {scene}, {member} (lahar; DEM not drawn)", fontsize=11)
    path = os.path.join(ROOT, "docs", "img", f"colima_{scene}_{member}.png")
    fig.savefig(path + ".tmp.png", dpi=90)
    os.replace(path + ".tmp.png", path)
    plt.close(fig)
    return path


def draw_hillshade(ax, dem_file, xlim, ylim):
    import numpy as np

    if dem_file.endswith(".asc"):
        head = {}
        with open(dem_file) as f:
            for _ in range(6):
                k, v = f.readline().split()
                head[k.lower()] = float(v)
        z = np.loadtxt(dem_file, skiprows=6)
        d = head["cellsize"]
        x0, y1 = head["xllcorner"], head["yllcorner"] + d * z.shape[0]
    else:
        from PIL import Image

        z = np.array(Image.open(dem_file), dtype=float)
        d, x0, y1 = 5.0, 641500.0, 2159000.0
    gy, gx = np.gradient(z, d)
    shade = np.clip(0.5 + 0.5 * (gx - gy) / np.hypot(1.0, np.hypot(gx, gy)), 0, 1)
    ext = (x0, x0 + d * z.shape[1], y1 - d * z.shape[0], y1)
    ax.imshow(shade, extent=ext, cmap="gray", vmin=0, vmax=1, origin="upper")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scene", choices=("tile5m", "tile5m-fine", "60m"), default="tile5m")
    ap.add_argument("--members", default=",".join(MEMBERS))
    ap.add_argument("--no-run", action="store_true")
    ap.add_argument("--no-maps", action="store_true")
    ap.add_argument("--hillshade", action="store_true", help="draw the DEM (local use only)")
    a = ap.parse_args()
    rows = []
    for member in a.members.split(","):
        path, out = variant(a.scene, member)
        with open(path, "rb") as f:
            sc = tomllib.load(f)
        name = sc["name"]
        if not a.no_run:
            print(f"running {member}: lahar run {os.path.relpath(path, ROOT)}", flush=True)
            w = run(path)
            print(f"  wall {w:.0f} s", flush=True)
        s = read_summary(out, name)
        if s is None:
            print(f"  {member}: no summary in {out}", flush=True)
            continue
        steps, wall = read_log_tail(out, name)
        img = None
        if not a.no_maps:
            img = draw(a.scene, member, out, name, a.hillshade, sc["topography"]["file"])
        rows.append((member, s, steps, wall, img))
    print()
    print("| member | stopped at (s) | runout L (m) | drop H (m) | H/L | reached area (m²) | deposit area (m²) | deposit volume (m³) | max thickness (m) | max speed (m/s) | exchange-limited cells | steps | wall (s) | cost / SW per cell-update |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for member, s, steps, wall, _ in rows:
        stop = f"{s['time']:.0f}" + ("" if s["flow_stopped"] else " (end time)")
        ratio = s["seconds_per_cell_update"] / max(s["shallow_water_seconds_per_cell_update"], 1e-300)
        print(
            f"| {member} | {stop} | {s['runout_length']:.0f} | {s['runout_drop']:.0f} | {s['drop_over_length']:.3f} | "
            f"{s['inundated_area']:.4g} | {s['deposit_area']:.4g} | {s['deposit_volume']:.4g} | {s['max_thickness']:.2f} | "
            f"{s['max_speed']:.1f} | {s['exchange_limited_cells']} | {steps} | {wall:.0f} | {ratio:.1f} |"
        )
    for member, s, _, _, img in rows:
        print(
            f"\n{member}: released solid {s['released_solid_volume']:.4g} m³, pore fluid {s['released_pore_fluid_volume']:.4g} m³; map {os.path.relpath(img, ROOT) if img else '-'}"
        )


if __name__ == "__main__":
    main()
