#!/usr/bin/env python3
"""Mesh the Soares-Frazão & Zech (2007) isolated-building flume with gmsh, at run time.

    python3 tools/make_soares_frazao_mesh.py OUT.msh --size 0.05 [--data DIR]

Geometry (the "data frame" of ../shared/data/soares_frazao_isolated_building/SOURCE.md: x along
the channel with x = 0 at the downstream face of the dam, y = 0 on the centreline; the ptha
frame is x + 7.55, y + 1.80):
  * channel x in [-7.55, 28.25] m (35.8 m), y in [-1.8, 1.8] m (3.6 m);
  * the two dam blocks from ptha_poly/dam_1.csv and dam_2.csv (x in [-0.8, 0], leaving the
    1 m gate y in [-0.5, 0.5]) cut out of the outer boundary;
  * the building from ptha_poly/building.csv (0.80 m x 0.40 m, turned 64 deg) as a hole.
The polygons are read from the data folder when the mesh is made; none is stored here.
Boundary groups: "outlet" (x = 28.25), "building" (the block), "walls" (everything else).
Bed (node z, read by lahar with `[topography] from_mesh_nodes = true`): 0, except the side
slopes of the reservoir described in SOURCE.md (ptha's model): in the reservoir (x < -0.8)
z = 0.155 (0.34 - d)/0.34 within d < 0.34 m of a side wall. The slope break lines y = ±1.46
are embedded in the reservoir so that the slopes start on cell edges, and so is the gate line
x = -0.8 between the blocks, so that the reservoir (initial level 0.4 m) is a union of cells.
Uniform target size --size (m); gmsh Frontal-Delaunay, one thread, RandomSeed 1 (rerunnable).
Needs the gmsh Python module and numpy.
"""

import argparse
import csv
import os
import sys

try:
    import gmsh
    import numpy as np
except ImportError:
    sys.exit("make_soares_frazao_mesh.py needs gmsh and numpy: pip install gmsh numpy")

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
PTHA_DX, PTHA_DY = 7.55, 1.80
X0, X1, HALF_W = -7.55, 28.25, 1.8
SLOPE_W, SLOPE_H = 0.34, 0.155


def data_dir():
    return os.path.join(
        os.environ.get("LAHAR_DATA", os.path.join(ROOT, "..", "shared", "data")),
        "soares_frazao_isolated_building",
    )


def read_poly(path):
    """x, y corners of a ptha polygon CSV, in the data frame."""
    pts = []
    with open(path, encoding="utf-8") as f:
        rd = csv.reader(f)
        next(rd)
        for r in rd:
            if r and r[0].strip():
                pts.append((round(float(r[0]) - PTHA_DX, 9), round(float(r[1]) - PTHA_DY, 9)))
    if len(pts) < 3:
        sys.exit(f"make_soares_frazao_mesh: {path}: expected at least 3 corners, found {len(pts)}")
    return pts


def bed(x, y):
    """Bed elevation (m) at (x, y): reservoir side slopes, else 0."""
    d = HALF_W - np.abs(y)
    return np.where((x < -0.8 + 1e-9) & (d < SLOPE_W), SLOPE_H * (SLOPE_W - d) / SLOPE_W, 0.0)


def build(out, size, ddir):
    dam1 = read_poly(os.path.join(ddir, "ptha_poly", "dam_1.csv"))
    dam2 = read_poly(os.path.join(ddir, "ptha_poly", "dam_2.csv"))
    bld = read_poly(os.path.join(ddir, "ptha_poly", "building.csv"))
    # the dam blocks touch the side walls: read their x extent and the gate edges
    dx0 = min(p[0] for p in dam1 + dam2)
    dx1 = max(p[0] for p in dam1 + dam2)
    g_lo = max(p[1] for p in dam1)  # top of the lower block (gate edge, y < 0)
    g_hi = min(p[1] for p in dam2)  # bottom of the upper block
    ys_lo, ys_hi = -HALF_W + SLOPE_W, HALF_W - SLOPE_W
    # corners, with the ends of the slope-break lines on the reservoir boundary
    outer = [
        (X0, -HALF_W), (dx0, -HALF_W), (dx0, ys_lo), (dx0, g_lo), (dx1, g_lo), (dx1, -HALF_W),
        (X1, -HALF_W), (X1, HALF_W), (dx1, HALF_W), (dx1, g_hi), (dx0, g_hi), (dx0, ys_hi),
        (dx0, HALF_W), (X0, HALF_W), (X0, ys_hi), (X0, ys_lo),
    ]
    gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("soares_frazao")
        gmsh.option.setNumber("General.NumThreads", 1)
        gmsh.option.setNumber("Mesh.MaxNumThreads2D", 1)
        gmsh.option.setNumber("Mesh.Algorithm", 6)
        gmsh.option.setNumber("Mesh.RandomSeed", 1)
        gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
        gmsh.option.setNumber("Mesh.SaveAll", 0)
        gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
        gmsh.option.setNumber("Mesh.Binary", 1)
        geo = gmsh.model.geo

        def loop(pts):
            p = [geo.addPoint(x, y, 0, size) for x, y in pts]
            lines = [geo.addLine(p[k], p[(k + 1) % len(p)]) for k in range(len(p))]
            return p, lines, geo.addCurveLoop(lines)

        o_pts, o_lines, o_loop = loop(outer)
        _, b_lines, b_loop = loop(bld)
        surf = geo.addPlaneSurface([o_loop, b_loop])
        # slope-break lines in the reservoir, between boundary points 15-2 and 14-11
        # and the gate line x = dx0 between the blocks (the reservoir's edge, where the
        # initial level jumps), between boundary points 3 and 10
        emb = [
            geo.addLine(o_pts[15], o_pts[2]),
            geo.addLine(o_pts[14], o_pts[11]),
            geo.addLine(o_pts[3], o_pts[10]),
        ]
        geo.synchronize()
        gmsh.model.mesh.embed(1, emb, 2, surf)
        outlet = [o_lines[6]]  # (X1, -W) -> (X1, W)
        walls = [line for k, line in enumerate(o_lines) if k != 6]
        gmsh.model.addPhysicalGroup(1, walls, name="walls")
        gmsh.model.addPhysicalGroup(1, outlet, name="outlet")
        gmsh.model.addPhysicalGroup(1, b_lines, name="building")
        gmsh.model.addPhysicalGroup(2, [surf], name="domain")
        gmsh.model.mesh.generate(2)
        tags, coords, _ = gmsh.model.mesh.getNodes()
        xyz = coords.reshape(-1, 3)
        z = bed(xyz[:, 0], xyz[:, 1])
        for t, (x, y, _), zz in zip(tags, xyz, z):
            if zz != 0.0:
                gmsh.model.mesh.setNode(int(t), [x, y, float(zz)], [])
        os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
        tmp = out + ".tmp.msh"
        gmsh.write(tmp)
        os.replace(tmp, out)
        _, tri, _ = gmsh.model.mesh.getElements(2)
        return sum(len(t) for t in tri), len(tags)
    finally:
        gmsh.finalize()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out")
    ap.add_argument("--size", type=float, default=0.05, help="target edge length (m)")
    ap.add_argument("--data", default=None, help="folder of the data set (default: from $LAHAR_DATA)")
    a = ap.parse_args()
    n_tri, n_nodes = build(a.out, a.size, a.data or data_dir())
    print(f"wrote {a.out}: {n_tri} triangles, {n_nodes} nodes, size {a.size} m")


if __name__ == "__main__":
    main()
