#!/usr/bin/env python3
"""Generate the small raster inputs of scenes/thacker/ (the Thacker convergence example).

    python3 tools/make_convergence_inputs.py      # from the repository root (needs numpy)

Thacker's planar oscillation in a paraboloid, SWASHES values (a = 1 m, h0 = 0.1 m,
eta = 0.5 m, L = 4 m; lahar::exact::thacker::ThackerPlanar::default()):

  bed.asc   b(x, y) = -h0 (1 - r^2/a^2), r measured from (2, 2), on a 0.025 m ESRI ASCII grid
            whose cell centres cover [-0.0125, 4.0125]^2 (162 x 162 cells). The bilinear
            interpolation of the grid differs from the paraboloid by at most
            (h0/a^2) d^2/2 = 3.1e-5 m (d = 0.025 m), 3 % of the finest-mesh depth error of
            tests/sw_thacker.rs.
  eta0.asc  the initial free surface eta h0/a^2 (2 X - eta), a plane (sampled exactly by the
            bilinear interpolation), on a 0.5 m grid whose cell centres cover [-0.25, 4.25]^2.

Values are written with 6 decimals (rounding below 5e-7 m).
"""

import os

import numpy as np

A, H0, ETA, L = 1.0, 0.1, 0.5, 4.0
OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "scenes", "thacker")


def write_asc(name, xll, yll, cell, n, f):
    """ESRI grid, n x n cells, row 0 = north; f(x, y) at the cell centres."""
    xc = xll + cell * (np.arange(n) + 0.5)
    yc = yll + cell * (n - np.arange(n) - 0.5)
    z = f(xc[None, :], yc[:, None])
    path = os.path.join(OUT, name)
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        fh.write(f"ncols {n}\nnrows {n}\nxllcorner {xll}\nyllcorner {yll}\n")
        fh.write(f"cellsize {cell}\nNODATA_value -9999\n")
        for row in z:
            fh.write(" ".join(f"{v:.6f}" for v in row))
            fh.write("\n")
    os.replace(tmp, path)
    print(f"wrote scenes/thacker/{name}: {n}x{n} cells of {cell} m, "
          f"values in [{z.min():.4f}, {z.max():.4f}]")


def bed(x, y):
    r2 = (x - L / 2) ** 2 + (y - L / 2) ** 2
    return -H0 * (1.0 - r2 / A**2)


def eta0(x, y):
    return ETA * H0 / A**2 * (2.0 * (x - L / 2) - ETA) + 0.0 * y


if __name__ == "__main__":
    os.makedirs(OUT, exist_ok=True)
    d = 0.025
    write_asc("bed.asc", -d, -d, d, int(round((L + 2 * d) / d)), bed)
    write_asc("eta0.asc", -0.5, -0.5, 0.5, 10, eta0)
