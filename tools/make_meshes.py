#!/usr/bin/env python3
"""Generate the test and example meshes of lahar into meshes/.

Made with gmsh 4.15.2 (PyPI wheel `gmsh`, run headless) and numpy, with
    python3 tools/make_meshes.py          # from the repository root
Every mesh uses the built-in geometry kernel, the Frontal-Delaunay 2D algorithm
(Mesh.Algorithm = 6), one thread and Mesh.RandomSeed = 1, so reruns with the same gmsh
version give byte-identical files. Sizes are imposed as characteristic lengths on the
corner points (uniform target size h). Only elements in physical groups are saved
(Mesh.SaveAll = 0): the surface group "domain" and the named boundary groups.

Files written (all in meshes/):
  square_v41_bin.msh, square_v41_ascii.msh, square_v22_ascii.msh, square_v22_bin.msh
      one L-shaped mesh, [0,1]^2 minus [0.5,1]x[0.5,1] (area 0.75), h = 0.1, written in
      four encodings; sides tagged by their outward normal: "south" (y=0), "east" (x=1 and
      x=0.5), "north" (y=0.5 and y=1), "west" (x=0).
  channel_{1,0.5,0.25}.msh   dam-break channel [0,100]x[0,4] m, h = 1, 0.5, 0.25 m;
      "west" (x=0), "east" (x=100), "walls" (y=0 and y=4).
  thacker_{0.1,0.05,0.025}.msh   Thacker paraboloid basin [0,4]x[0,4] m; "walls".
  bump_{0.2,0.1}.msh   bump channel [0,25]x[0,1] m; "inflow" (x=0), "outflow" (x=25),
      "walls" (y=0 and y=1).
  valley.msh   default-scene valley [0,2000]x[0,1000] m, h = 25 m; "outlet" (x=2000),
      "walls" (the other three sides).
  valley_bed.asc   ESRI ASCII grid DEM for the valley (see `valley_bed` for the formula).
All non-square meshes are MSH 4.1 binary (smallest files).
"""

import os
import sys

try:
    import gmsh
except ImportError:
    sys.exit("make_meshes.py needs the gmsh Python module: pip install gmsh")
try:
    import numpy as np
except ImportError:
    sys.exit("make_meshes.py needs numpy: pip install numpy")

RECORDED_GMSH_VERSION = "4.15.2"
OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "meshes")


def start(name):
    """A fresh model with the reproducible meshing options."""
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.clear()
    gmsh.model.add(name)
    gmsh.option.setNumber("General.NumThreads", 1)
    gmsh.option.setNumber("Mesh.MaxNumThreads2D", 1)
    gmsh.option.setNumber("Mesh.Algorithm", 6)  # Frontal-Delaunay
    gmsh.option.setNumber("Mesh.RandomSeed", 1)
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
    gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 1)
    gmsh.option.setNumber("Mesh.ElementOrder", 1)
    gmsh.option.setNumber("Mesh.RecombineAll", 0)
    gmsh.option.setNumber("Mesh.SaveAll", 0)


def polygon(corners, side_groups, h):
    """Mesh the polygon `corners` (anticlockwise) with size h.

    side_groups[i] is the physical-group name of the side corners[i] -> corners[i+1].
    """
    geo = gmsh.model.geo
    pts = [geo.addPoint(x, y, 0.0, h) for (x, y) in corners]
    lines = [geo.addLine(pts[i], pts[(i + 1) % len(pts)]) for i in range(len(pts))]
    loop = geo.addCurveLoop(lines)
    surf = geo.addPlaneSurface([loop])
    geo.synchronize()
    names = []
    for name in side_groups:
        if name not in names:
            names.append(name)
    for name in names:
        members = [lines[i] for i, g in enumerate(side_groups) if g == name]
        gmsh.model.addPhysicalGroup(1, members, name=name)
    gmsh.model.addPhysicalGroup(2, [surf], name="domain")
    gmsh.model.mesh.generate(2)


def rectangle(x0, y0, x1, y1, h, south, east, north, west):
    """Mesh an axis-aligned rectangle; the arguments name the four sides' groups."""
    polygon([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], [south, east, north, west], h)


def n_triangles():
    types, tags, _ = gmsh.model.mesh.getElements(2)
    return sum(len(t) for ty, t in zip(types, tags) if ty == 2)


def write(filename, version=4.1, binary=True):
    """Write the current mesh (atomically: temporary name, then rename)."""
    gmsh.option.setNumber("Mesh.MshFileVersion", version)
    gmsh.option.setNumber("Mesh.Binary", 1 if binary else 0)
    path = os.path.join(OUT, filename)
    tmp = os.path.join(OUT, ".tmp_" + filename)
    gmsh.write(tmp)
    os.replace(tmp, path)
    kind = "binary" if binary else "ASCII"
    print(
        f"wrote meshes/{filename:24s} MSH {version} {kind:6s} "
        f"{n_triangles():7d} triangles {os.path.getsize(path):9d} bytes"
    )


def valley_bed(x, y):
    """Synthetic V-shaped valley sloping down to the east (metres).

    z = 200 - 0.08 x + 0.15 |y - 500|
        + 4 exp(-((x - 700)^2 + (y - 470)^2) / (2 * 60^2))
        + 3 exp(-((x - 1300)^2 + (y - 540)^2) / (2 * 80^2))
    i.e. an 8 % down-valley slope towards x = 2000, 15 % side slopes towards the thalweg
    y = 500, and two small smooth Gaussian bumps near the thalweg.
    """
    return (
        200.0
        - 0.08 * x
        + 0.15 * np.abs(y - 500.0)
        + 4.0 * np.exp(-((x - 700.0) ** 2 + (y - 470.0) ** 2) / (2.0 * 60.0**2))
        + 3.0 * np.exp(-((x - 1300.0) ** 2 + (y - 540.0) ** 2) / (2.0 * 80.0**2))
    )


def write_valley_dem(filename="valley_bed.asc"):
    """ESRI ASCII grid, 10 m cells covering [-20, 2020] x [-20, 1020], values at cell centres.

    Row 0 of the grid is the northern row (ESRI convention). No NODATA cell is used.
    """
    cell = 10.0
    xll, yll = -20.0, -20.0
    ncols = int(round((2020.0 - xll) / cell))
    nrows = int(round((1020.0 - yll) / cell))
    xc = xll + cell * (np.arange(ncols) + 0.5)
    yc = yll + cell * (nrows - np.arange(nrows) - 0.5)  # north to south
    z = valley_bed(xc[None, :], yc[:, None])
    path = os.path.join(OUT, filename)
    tmp = os.path.join(OUT, ".tmp_" + filename)
    with open(tmp, "w") as f:
        f.write(f"ncols {ncols}\nnrows {nrows}\n")
        f.write(f"xllcorner {xll:.1f}\nyllcorner {yll:.1f}\n")
        f.write(f"cellsize {cell:.1f}\nNODATA_value -9999\n")
        for row in z:
            f.write(" ".join(f"{v:.3f}" for v in row))
            f.write("\n")
    os.replace(tmp, path)
    print(
        f"wrote meshes/{filename:24s} ESRI ASCII grid {ncols}x{nrows} cells of {cell} m, "
        f"z in [{z.min():.2f}, {z.max():.2f}] m"
    )


def main():
    os.makedirs(OUT, exist_ok=True)
    gmsh.initialize(["make_meshes"], readConfigFiles=False)
    if gmsh.__version__ != RECORDED_GMSH_VERSION:
        print(
            f"note: gmsh {gmsh.__version__} differs from the recorded "
            f"{RECORDED_GMSH_VERSION}; meshes may differ from the committed ones"
        )

    # L-shape: [0,1]^2 minus the upper-right quarter.
    start("square")
    polygon(
        [(0, 0), (1, 0), (1, 0.5), (0.5, 0.5), (0.5, 1), (0, 1)],
        ["south", "east", "north", "east", "north", "west"],
        0.1,
    )
    write("square_v41_bin.msh", 4.1, True)
    write("square_v41_ascii.msh", 4.1, False)
    write("square_v22_ascii.msh", 2.2, False)
    write("square_v22_bin.msh", 2.2, True)

    for h in ["1", "0.5", "0.25"]:
        start("channel")
        rectangle(0, 0, 100, 4, float(h), "walls", "east", "walls", "west")
        write(f"channel_{h}.msh")

    for h in ["0.1", "0.05", "0.025"]:
        start("thacker")
        rectangle(0, 0, 4, 4, float(h), "walls", "walls", "walls", "walls")
        write(f"thacker_{h}.msh")

    for h in ["0.2", "0.1"]:
        start("bump")
        rectangle(0, 0, 25, 1, float(h), "walls", "outflow", "walls", "inflow")
        write(f"bump_{h}.msh")

    start("valley")
    rectangle(0, 0, 2000, 1000, 25.0, "walls", "outlet", "walls", "walls")
    write("valley.msh")
    write_valley_dem()

    gmsh.finalize()


if __name__ == "__main__":
    main()
