#!/usr/bin/env python3
"""Convert a TELEMAC Selafin mesh (.slf + .cli) into a gmsh MSH 2.2 ASCII mesh for lahar.

    python3 tools/slf_to_msh.py MESH.slf OUT.msh [--cli MESH.cli] [--bed-variable NAME]

What is written
  * one node per Selafin node, with z = the bed variable (default: the first variable whose
    name starts with BOTTOM or FOND), so a lahar scene reads the bed with
    `[topography] from_mesh_nodes = true` (per triangle: mean of its three nodes' z);
  * one triangle per Selafin element, in the physical surface group "domain", with the
    Selafin orientation kept (anticlockwise in the Malpasset files);
  * one line element per boundary edge of the triangulation (an edge with one triangle),
    in a physical line group named from the TELEMAC boundary codes (LIHBOR, LIUBOR,
    LIVBOR, columns 1-3 of the .cli) of its two end nodes: "wall" when both are 2 2 2
    (solid), otherwise "cli_HUV" with the codes of the first non-wall end node (e.g.
    "cli_544" for a prescribed depth). Without a .cli every boundary edge is "wall".

Checks made (each failure stops with a message naming the file and the record):
  * the Fortran record markers (4-byte big-endian lengths before and after each record)
    agree; 32-bit (SERAFIN) and 64-bit (SERAFIND) float files are both read;
  * connectivity numbers are in 1..NPOIN, triangles have a positive area;
  * the set of boundary nodes of the triangulation equals the set of nodes listed in the
    .cli (column 12).

The format is the one described in ../shared/data/malpasset/SOURCE.md: title (80 chars),
NBV(1) NBV(2), NBV(1)+NBV(2) variable names (32 chars), 10 integers IPARAM (IPARAM(10) = 1:
a 6-integer date record follows), NELEM NPOIN NDP 1, IKLE (NELEM*NDP, 1-based), IPOBO (NPOIN),
X (NPOIN), Y (NPOIN), then per time: a time record and one NPOIN record per variable.
Only the first time record is read. A stray byte after the last record is ignored.

`--summary` prints counts and ranges (nodes, triangles, boundary nodes, area range, bed
range, the variables with their ranges and integrals over the mesh at t = 0; the integral of
WATER DEPTH is the initial water volume) and writes nothing unless OUT is given.
Needs numpy.
"""

import argparse
import os
import struct
import sys

try:
    import numpy as np
except ImportError:
    sys.exit("slf_to_msh.py needs numpy: pip install numpy")


class SelafinError(Exception):
    """A Selafin or .cli file that cannot be read; the message names the file and record."""


class Selafin:
    """The first time step of a Selafin file: mesh, boundary flags and node variables."""

    def __init__(self, path):
        self.path = path
        with open(path, "rb") as f:
            self._data = f.read()
        self._pos = 0
        self._record_no = 0
        title = self._record("title")
        self.title = "".join(c if c.isprintable() else " " for c in title.decode("latin-1")).rstrip()
        nbv = self._ints(self._record("NBV"), "NBV")
        if len(nbv) != 2:
            raise self._err("NBV", f"expected 2 integers, found {len(nbv)}")
        nvar = nbv[0] + nbv[1]
        self.var_names = []
        for k in range(nvar):
            name = self._record(f"variable name {k + 1}")
            self.var_names.append(name[:16].decode("latin-1").strip())
        iparam = self._ints(self._record("IPARAM"), "IPARAM")
        if len(iparam) != 10:
            raise self._err("IPARAM", f"expected 10 integers, found {len(iparam)}")
        if iparam[9] == 1:
            self._record("date")
        dims = self._ints(self._record("NELEM NPOIN NDP 1"), "NELEM NPOIN NDP 1")
        if len(dims) != 4:
            raise self._err("NELEM NPOIN NDP 1", f"expected 4 integers, found {len(dims)}")
        self.nelem, self.npoin, self.ndp = dims[0], dims[1], dims[2]
        if self.ndp != 3:
            raise self._err("NELEM NPOIN NDP 1", f"NDP = {self.ndp}: only triangles (3) are supported")
        ikle = np.array(self._ints(self._record("IKLE"), "IKLE"), dtype=np.int64)
        if ikle.size != self.nelem * 3:
            raise self._err("IKLE", f"expected {self.nelem * 3} integers, found {ikle.size}")
        if ikle.min() < 1 or ikle.max() > self.npoin:
            raise self._err("IKLE", f"node numbers span {ikle.min()}..{ikle.max()}, expected 1..{self.npoin}")
        self.triangles = ikle.reshape(self.nelem, 3) - 1
        self.ipobo = np.array(self._ints(self._record("IPOBO"), "IPOBO"), dtype=np.int64)
        xrec = self._record("X")
        self.float_size = len(xrec) // self.npoin
        if self.float_size not in (4, 8) or len(xrec) != self.float_size * self.npoin:
            raise self._err("X", f"{len(xrec)} bytes is not NPOIN = {self.npoin} floats")
        self.x = self._floats(xrec, "X")
        self.y = self._floats(self._record("Y"), "Y")
        self.time = None
        self.values = {}
        if self._pos < len(self._data) - 1:
            trec = self._record("time")
            self.time = float(self._floats(trec, "time")[0])
            for name in self.var_names:
                self.values[name] = self._floats(self._record(f"variable {name}"), name)

    def _err(self, what, msg):
        return SelafinError(f"{self.path}: record {self._record_no} ({what}): {msg}")

    def _record(self, what):
        self._record_no += 1
        d, p = self._data, self._pos
        if p + 4 > len(d):
            raise self._err(what, "the file ends before this record")
        (n,) = struct.unpack(">i", d[p : p + 4])
        if n < 0 or p + 8 + n > len(d):
            raise self._err(what, f"record length {n} runs past the end of the file")
        body = d[p + 4 : p + 4 + n]
        (n2,) = struct.unpack(">i", d[p + 4 + n : p + 8 + n])
        if n2 != n:
            raise self._err(what, f"leading record length {n} and trailing length {n2} differ")
        self._pos = p + 8 + n
        return body

    def _ints(self, body, what):
        if len(body) % 4:
            raise self._err(what, f"{len(body)} bytes is not a whole number of 4-byte integers")
        return list(np.frombuffer(body, dtype=">i4").astype(np.int64))

    def _floats(self, body, what):
        fs = getattr(self, "float_size", 4)
        if len(body) % fs:
            raise self._err(what, f"{len(body)} bytes is not a whole number of {fs}-byte floats")
        return np.frombuffer(body, dtype=">f4" if fs == 4 else ">f8").astype(np.float64)

    def bed(self, name=None):
        """The bed variable at the nodes (by name, or the first BOTTOM/FOND variable)."""
        if name is None:
            for v in self.var_names:
                if v.upper().startswith(("BOTTOM", "FOND")):
                    name = v
                    break
            else:
                raise SelafinError(
                    f"{self.path}: no bed variable (BOTTOM or FOND) among {self.var_names}; "
                    "give one with --bed-variable"
                )
        if name not in self.values:
            raise SelafinError(f"{self.path}: no variable {name!r} at t = 0 (variables: {self.var_names})")
        return self.values[name]

    def areas(self):
        """Signed triangle areas (m²)."""
        t = self.triangles
        x, y = self.x, self.y
        return 0.5 * (
            (x[t[:, 1]] - x[t[:, 0]]) * (y[t[:, 2]] - y[t[:, 0]])
            - (x[t[:, 2]] - x[t[:, 0]]) * (y[t[:, 1]] - y[t[:, 0]])
        )


def read_cli(path, npoin):
    """Boundary codes per node from a .cli: dict node (0-based) -> (LIHBOR, LIUBOR, LIVBOR)."""
    codes = {}
    with open(path, "r", encoding="latin-1") as f:
        for lineno, line in enumerate(f, 1):
            parts = line.split()
            if not parts:
                continue
            if len(parts) < 12:
                raise SelafinError(f"{path}: line {lineno}: expected 13 columns, found {len(parts)}")
            try:
                h, u, v = int(parts[0]), int(parts[1]), int(parts[2])
                node = int(parts[11])
            except ValueError as e:
                raise SelafinError(f"{path}: line {lineno}: {e}") from None
            if not 1 <= node <= npoin:
                raise SelafinError(f"{path}: line {lineno}: node {node} outside 1..{npoin}")
            codes[node - 1] = (h, u, v)
    return codes


def boundary_edges(triangles):
    """Edges (a, b) with one triangle, oriented as in that triangle."""
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    key = np.sort(e, axis=1)
    _, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)
    if counts.max() > 2:
        raise SelafinError(f"an edge is shared by {counts.max()} triangles (not a 2D manifold mesh)")
    return e[counts[inv] == 1]


def edge_tag(codes, a, b):
    """Tag name of a boundary edge from its end nodes' codes."""
    if codes is None:
        return "wall"
    ca, cb = codes.get(a), codes.get(b)
    for c in (ca, cb):
        if c is not None and c != (2, 2, 2):
            return "cli_%d%d%d" % c
    return "wall"


def convert(slf, out_path, cli_path=None, bed_name=None):
    """Write the MSH 2.2 ASCII file; return a dict of counts and ranges."""
    bed = slf.bed(bed_name)
    area = slf.areas()
    if (area <= 0).any():
        k = int(np.argmin(area))
        raise SelafinError(f"{slf.path}: element {k + 1} has area {area[k]:.6g} m² (expected > 0)")
    edges = boundary_edges(slf.triangles)
    bnodes = set(np.unique(edges).tolist())
    codes = None
    if cli_path is not None:
        codes = read_cli(cli_path, slf.npoin)
        if set(codes) != bnodes:
            only_cli = sorted(set(codes) - bnodes)[:5]
            only_mesh = sorted(bnodes - set(codes))[:5]
            raise SelafinError(
                f"{cli_path}: its {len(codes)} boundary nodes differ from the {len(bnodes)} boundary "
                f"nodes of {slf.path} (first in .cli only: {[n + 1 for n in only_cli]}, "
                f"first in mesh only: {[n + 1 for n in only_mesh]})"
            )
    tags = [edge_tag(codes, int(a), int(b)) for a, b in edges]
    names = sorted(set(tags))
    phys = {n: i + 1 for i, n in enumerate(names)}
    dom = len(names) + 1
    if out_path is not None:
        tmp = out_path + ".tmp"
        with open(tmp, "w") as f:
            f.write("$MeshFormat\n2.2 0 8\n$EndMeshFormat\n")
            f.write("$PhysicalNames\n%d\n" % (len(names) + 1))
            for n in names:
                f.write('1 %d "%s"\n' % (phys[n], n))
            f.write('2 %d "domain"\n$EndPhysicalNames\n' % dom)
            f.write("$Nodes\n%d\n" % slf.npoin)
            f.writelines(
                "%d %.17g %.17g %.9g\n" % (i + 1, slf.x[i], slf.y[i], bed[i]) for i in range(slf.npoin)
            )
            f.write("$EndNodes\n$Elements\n%d\n" % (len(edges) + slf.nelem))
            k = 0
            for (a, b), t in zip(edges, tags):
                k += 1
                f.write("%d 1 2 %d %d %d %d\n" % (k, phys[t], phys[t], a + 1, b + 1))
            for tri in slf.triangles:
                k += 1
                f.write("%d 2 2 %d 1 %d %d %d\n" % (k, dom, tri[0] + 1, tri[1] + 1, tri[2] + 1))
            f.write("$EndElements\n")
        os.replace(tmp, out_path)
    return {
        "triangles": slf.nelem,
        "nodes": slf.npoin,
        "boundary_nodes": len(bnodes),
        "boundary_edges": len(edges),
        "tags": {n: tags.count(n) for n in names},
        "area_min": float(area.min()),
        "area_max": float(area.max()),
        "area_total": float(area.sum()),
        "bed_min": float(bed.min()),
        "bed_max": float(bed.max()),
        "x_range": (float(slf.x.min()), float(slf.x.max())),
        "y_range": (float(slf.y.min()), float(slf.y.max())),
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("slf", help="Selafin mesh (.slf)")
    ap.add_argument("out", nargs="?", help="gmsh file to write (MSH 2.2 ASCII)")
    ap.add_argument("--cli", help="TELEMAC boundary file (default: the .slf with .cli, if it exists)")
    ap.add_argument("--bed-variable", help="name of the bed variable (default: BOTTOM/FOND)")
    ap.add_argument("--summary", action="store_true", help="print counts and ranges")
    a = ap.parse_args(argv)
    cli = a.cli
    if cli is None:
        guess = os.path.splitext(a.slf)[0] + ".cli"
        cli = guess if os.path.exists(guess) else None
    try:
        slf = Selafin(a.slf)
        info = convert(slf, a.out, cli, a.bed_variable)
    except (SelafinError, OSError) as e:
        sys.exit(f"slf_to_msh: {e}")
    if a.summary or a.out is None:
        print(f"{a.slf}: {slf.title}")
        for k, v in info.items():
            print(f"  {k}: {v}")
        area = slf.areas()
        for name in slf.var_names:
            if name in slf.values:
                v = slf.values[name]
                integral = float((v[slf.triangles].mean(axis=1) * area).sum())
                print(
                    f"  variable {name!r} at t = {slf.time}: {v.min():.6g} .. {v.max():.6g}, "
                    f"integral {integral:.9e} (per triangle: mean of its nodes x area)"
                )
    if a.out:
        print(f"wrote {a.out}: {info['nodes']} nodes, {info['triangles']} triangles, "
              f"{info['boundary_edges']} boundary edges {info['tags']}")


if __name__ == "__main__":
    main()
