#!/usr/bin/env python3
"""Meshes for the Colima debris-flow scenes (scenes/colima/), written into out/colima/.

The meshes are rectangles in UTM zone 13N (EPSG:32613) coordinates inside the two Colima DEMs
of ../shared/data/colima_dem (see its SOURCE.md); only the extents of the DEMs are used, no
DEM value, and nothing is committed. Sizes are graded with the distance from the release
point (gmsh Distance + Threshold fields), so the release and the first kilometres of the path
are resolved and the far field is cheap.

    python3 tools/make_colima_meshes.py            # both meshes
    python3 tools/make_colima_meshes.py tile5m     # one of them

Meshes (MSH 4.1 binary, surface group "domain", boundary group "walls"):
  colima_tile5m.msh  E 642500-645900, N 2155600-2158900 on the 5 m tile: 6 m within 150 m of
                     the release at (644956, 2157970) (TITAN2D's pile centre), growing to 25 m
                     beyond 1.5 km.
  colima_tile5m-fine.msh  the same, 3 m within 300 m of the release (a refinement check of the
                     tile runs: the 2 m release is thinner than the bed steps of 6 m cells).
  colima_60m.msh     E 638000-653000, N 2146500-2161500 on the 60 m grid: 20 m within 400 m
                     of the release at (644950, 2157850) (the upper west flank of Volcán de
                     Colima on that grid), growing to 150 m beyond 6 km.
Reruns with the same gmsh version give identical files (one thread, fixed seed).
"""

import os
import sys

try:
    import gmsh
except ImportError:
    sys.exit("make_colima_meshes.py needs the gmsh Python module: pip install gmsh")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "out", "colima")

MESHES = {
    # name: (x0, y0, x1, y1, release point, fine size, fine radius, coarse size, coarse radius)
    "tile5m": (642500.0, 2155600.0, 645900.0, 2158900.0, (644956.0, 2157970.0), 6.0, 150.0, 25.0, 1500.0),
    "tile5m-fine": (642500.0, 2155600.0, 645900.0, 2158900.0, (644956.0, 2157970.0), 3.0, 300.0, 25.0, 1500.0),
    "60m": (638000.0, 2146500.0, 653000.0, 2161500.0, (644950.0, 2157850.0), 20.0, 400.0, 150.0, 6000.0),
}


def make(name):
    x0, y0, x1, y1, (xr, yr), h_fine, r_fine, h_coarse, r_coarse = MESHES[name]
    gmsh.initialize()
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.model.add(name)
    gmsh.option.setNumber("General.NumThreads", 1)
    gmsh.option.setNumber("Mesh.MaxNumThreads2D", 1)
    gmsh.option.setNumber("Mesh.Algorithm", 6)
    gmsh.option.setNumber("Mesh.RandomSeed", 1)
    gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
    gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
    gmsh.option.setNumber("Mesh.SaveAll", 0)
    geo = gmsh.model.geo
    pts = [geo.addPoint(x, y, 0.0) for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1))]
    centre = geo.addPoint(xr, yr, 0.0)
    lines = [geo.addLine(pts[i], pts[(i + 1) % 4]) for i in range(4)]
    loop = geo.addCurveLoop(lines)
    surf = geo.addPlaneSurface([loop])
    geo.synchronize()
    gmsh.model.mesh.embed(0, [centre], 2, surf)
    f_dist = gmsh.model.mesh.field.add("Distance")
    gmsh.model.mesh.field.setNumbers(f_dist, "PointsList", [centre])
    f_thr = gmsh.model.mesh.field.add("Threshold")
    gmsh.model.mesh.field.setNumber(f_thr, "InField", f_dist)
    gmsh.model.mesh.field.setNumber(f_thr, "SizeMin", h_fine)
    gmsh.model.mesh.field.setNumber(f_thr, "SizeMax", h_coarse)
    gmsh.model.mesh.field.setNumber(f_thr, "DistMin", r_fine)
    gmsh.model.mesh.field.setNumber(f_thr, "DistMax", r_coarse)
    gmsh.model.mesh.field.setAsBackgroundMesh(f_thr)
    gmsh.model.addPhysicalGroup(1, lines, name="walls")
    gmsh.model.addPhysicalGroup(2, [surf], name="domain")
    gmsh.model.mesh.generate(2)
    types, tags, _ = gmsh.model.mesh.getElements(2)
    n = sum(len(t) for t in tags)
    os.makedirs(OUT, exist_ok=True)
    path = os.path.join(OUT, f"colima_{name}.msh")
    gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
    gmsh.option.setNumber("Mesh.Binary", 1)
    gmsh.write(path + ".tmp.msh")
    os.replace(path + ".tmp.msh", path)
    gmsh.finalize()
    print(f"wrote {path}: {n} triangles")


def main():
    names = sys.argv[1:] or list(MESHES)
    for n in names:
        if n not in MESHES:
            sys.exit(f"make_colima_meshes.py: unknown mesh `{n}` (known: {', '.join(MESHES)})")
        make(n)


if __name__ == "__main__":
    main()
