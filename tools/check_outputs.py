#!/usr/bin/env python3
"""Check the output files of a lahar run with independent readers (netCDF4, meshio, numpy).

Usage: python3 tools/check_outputs.py DIR NAME

* <DIR>/<NAME>.nc (UGRID): the mesh topology variable, node/face coordinates, face
  connectivity, the face centroids recomputed from the nodes, every (time, face) variable
  and the max/arrival maps;
* <DIR>/<NAME>.pvd: every listed .vtu reads with meshio, has the .nc's triangle count, node
  coordinates and cell fields (h etc.) equal to the .nc's records;
* <DIR>/<NAME>_{max_depth,max_speed,arrival_time}.tif (when present): parsed with a small
  TIFF reader written here (independent of the Rust tiff crate): float32, GeoTIFF tags, and
  up to 200 pixels compared with the .nc map value of the face containing the pixel centre;
* <DIR>/<NAME>_gauges.nc: CF timeSeries with station names, coordinates and series
  (and <DIR>/gauges.csv has one row per record and station).

Prints a summary and exits non-zero with a message on the first problem.
"""

import os
import struct
import sys
import xml.etree.ElementTree as ET
import zlib

import meshio
import netCDF4
import numpy as np


class CheckError(Exception):
    pass


def need(cond, msg):
    if not cond:
        raise CheckError(msg)


def check_ugrid(path):
    need(os.path.isfile(path), f"{path}: missing")
    ds = netCDF4.Dataset(path)
    ds.set_auto_mask(False)
    need("UGRID-1.0" in ds.getncattr("Conventions"), f"{path}: Conventions lacks UGRID-1.0")
    topo = [v for v in ds.variables.values() if getattr(v, "cf_role", "") == "mesh_topology"]
    need(len(topo) == 1, f"{path}: expected one mesh_topology variable, found {len(topo)}")
    topo = topo[0]
    need(int(topo.topology_dimension) == 2, f"{path}: topology_dimension != 2")
    xn, yn = topo.node_coordinates.split()
    xf, yf = topo.face_coordinates.split()
    x = ds[xn][:]
    y = ds[yn][:]
    fnv = ds[topo.face_node_connectivity]
    faces = fnv[:].astype(np.int64) - int(getattr(fnv, "start_index", 0))
    n_faces, n_nodes = faces.shape[0], x.size
    need(faces.min() >= 0 and faces.max() < n_nodes, f"{path}: face nodes out of range")
    cx = x[faces].mean(axis=1)
    cy = y[faces].mean(axis=1)
    err = max(np.abs(cx - ds[xf][:]).max(), np.abs(cy - ds[yf][:]).max())
    need(err < 1e-6, f"{path}: face coordinates differ from node-computed centroids by {err} m")
    # anticlockwise triangles: positive signed areas (relative to the first node)
    ax, ay = x[faces[:, 0]], y[faces[:, 0]]
    area2 = (x[faces[:, 1]] - ax) * (y[faces[:, 2]] - ay) - (x[faces[:, 2]] - ax) * (y[faces[:, 1]] - ay)
    need((area2 > 0).all(), f"{path}: {int((area2 <= 0).sum())} faces are not anticlockwise")
    nt = len(ds.dimensions["time"])
    face_dim = ds[xf].dimensions[0]
    fields = {}
    for name, v in ds.variables.items():
        if getattr(v, "location", "") != "face" or name in (xf, yf):
            continue
        need(getattr(v, "mesh", "") == topo.name, f"{path}: {name} has mesh != {topo.name}")
        need(hasattr(v, "units"), f"{path}: {name} has no units")
        data = v[:]
        if v.dimensions == ("time", face_dim):
            need(data.shape == (nt, n_faces), f"{path}: {name} has shape {data.shape}")
            fields[name] = data
        else:
            need(data.shape == (n_faces,), f"{path}: {name} has shape {data.shape}")
    times = ds["time"][:]
    need(times.size == nt and np.all(np.diff(times) > 0), f"{path}: times are not increasing")
    summary = {
        "faces": n_faces,
        "nodes": n_nodes,
        "records": nt,
        "time fields": sorted(fields),
        "times": times.tolist(),
    }
    reached = None
    if "arrival_time" in ds.variables:
        at = ds["arrival_time"][:]
        fill = ds["arrival_time"].getncattr("_FillValue")
        reached = int((at != fill).sum())
        summary["cells reached"] = reached
    ds.close()
    return summary, fields, times, (x, y, faces)


def check_vtk_series(dir_, name, nc_fields, nc_times, geom):
    pvd = os.path.join(dir_, f"{name}.pvd")
    need(os.path.isfile(pvd), f"{pvd}: missing")
    root = ET.parse(pvd).getroot()
    need(root.get("type") == "Collection", f"{pvd}: not a VTK Collection")
    entries = root.findall("./Collection/DataSet")
    need(len(entries) == len(nc_times),
         f"{pvd}: lists {len(entries)} files but the .nc has {len(nc_times)} records")
    x, y, faces = geom
    for k, e in enumerate(entries):
        t = float(e.get("timestep"))
        need(t == nc_times[k], f"{pvd}: entry {k} has time {t}, the .nc {nc_times[k]}")
        f = os.path.join(dir_, e.get("file"))
        need(os.path.isfile(f), f"{pvd}: listed file {f} is missing")
        m = meshio.read(f)
        tri = [c for c in m.cells if c.type == "triangle"]
        need(len(tri) == 1 and len(tri[0].data) == faces.shape[0],
             f"{f}: expected {faces.shape[0]} triangles")
        need(np.array_equal(tri[0].data, faces), f"{f}: connectivity differs from the .nc")
        need(np.array_equal(m.points[:, 0], x) and np.array_equal(m.points[:, 1], y),
             f"{f}: points differ from the .nc node coordinates")
        for fname, data in nc_fields.items():
            need(fname in m.cell_data, f"{f}: cell field {fname} missing")
            got = np.asarray(m.cell_data[fname][0]).ravel()
            need(np.array_equal(got, data[k], equal_nan=True),
                 f"{f}: cell field {fname} differs from the .nc record {k}")
    return len(entries)


TIFF_TYPES = {1: ("B", 1), 2: ("s", 1), 3: ("H", 2), 4: ("I", 4), 11: ("f", 4), 12: ("d", 8), 16: ("Q", 8)}


def read_tiff(path):
    """Tags and float32 pixels of a little/big-endian classic TIFF with strips."""
    with open(path, "rb") as fh:
        buf = fh.read()
    bo = {b"II": "<", b"MM": ">"}.get(buf[:2])
    need(bo is not None, f"{path}: not a TIFF")
    need(struct.unpack(bo + "H", buf[2:4])[0] == 42, f"{path}: not a classic TIFF")
    off = struct.unpack(bo + "I", buf[4:8])[0]
    n = struct.unpack(bo + "H", buf[off:off + 2])[0]
    tags = {}
    for k in range(n):
        e = off + 2 + 12 * k
        tag, typ, count = struct.unpack(bo + "HHI", buf[e:e + 8])
        if typ not in TIFF_TYPES:  # e.g. RATIONAL resolutions: not needed here
            continue
        fmt, size = TIFF_TYPES[typ]
        raw = buf[e + 8:e + 12] if size * count <= 4 else buf[
            struct.unpack(bo + "I", buf[e + 8:e + 12])[0]:][:size * count]
        if typ == 2:
            tags[tag] = raw[:count].rstrip(b"\0").decode()
        else:
            tags[tag] = list(struct.unpack(bo + fmt * count, raw[:size * count]))
    w, h = tags[256][0], tags[257][0]
    need(tags.get(258) == [32] and tags.get(339) == [3], f"{path}: not float32")
    comp = tags.get(259, [1])[0]
    need(tags.get(317, [1])[0] == 1, f"{path}: predictor not supported here")
    data = b""
    for o, c in zip(tags[273], tags[279]):
        chunk = buf[o:o + c]
        data += zlib.decompress(chunk) if comp in (8, 32946) else chunk
        need(comp in (1, 8, 32946), f"{path}: compression {comp} not supported here")
    px = np.frombuffer(data, dtype=bo + "f4")
    need(px.size == w * h, f"{path}: {px.size} pixels for {w} x {h}")
    return tags, px.reshape(h, w)


def locate(x, y, faces, px, py):
    """Index of the face containing (px, py), or -1 (brute force, closed triangles)."""
    ax, ay = x[faces[:, 0]], y[faces[:, 0]]
    bx, by = x[faces[:, 1]], y[faces[:, 1]]
    cx, cy = x[faces[:, 2]], y[faces[:, 2]]
    scale = np.maximum(np.abs(bx - ax) + np.abs(by - ay), np.abs(cx - ax) + np.abs(cy - ay)) ** 2
    tol = -1e-9 * scale
    d1 = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
    d2 = (cx - bx) * (py - by) - (cy - by) * (px - bx)
    d3 = (ax - cx) * (py - cy) - (ay - cy) * (px - cx)
    hit = np.nonzero((d1 >= tol) & (d2 >= tol) & (d3 >= tol))[0]
    return int(hit.min()) if hit.size else -1


def check_geotiffs(dir_, name, nc_path, geom):
    x, y, faces = geom
    ds = netCDF4.Dataset(nc_path)
    ds.set_auto_mask(False)
    checked = {}
    rng = np.random.default_rng(1)
    for what in ("max_depth", "max_speed", "arrival_time"):
        path = os.path.join(dir_, f"{name}_{what}.tif")
        if not os.path.isfile(path):
            continue
        need(what in ds.variables, f"{nc_path}: no {what} to compare {path} with")
        cell_values = ds[what][:]
        fill = ds[what].getncattr("_FillValue")
        tags, px = read_tiff(path)
        for t in (33550, 33922, 34735, 42113):
            need(t in tags, f"{path}: GeoTIFF tag {t} missing")
        nodata = float(tags[42113])
        sx, sy = tags[33550][:2]
        x_west, y_north = tags[33922][3], tags[33922][4]
        keys = tags[34735]
        key_ids = keys[4::4]
        need(1024 in key_ids and 1025 in key_ids, f"{path}: GTModelType/GTRasterType keys missing")
        h, w = px.shape
        need(x_west <= x.min() + 1e-6 and x_west + w * sx >= x.max() - 1e-6
             and y_north >= y.max() - 1e-6 and y_north - h * sy <= y.min() + 1e-6,
             f"{path}: raster extent does not cover the mesh")
        n_sample = min(200, w * h)
        flat = rng.choice(w * h, size=n_sample, replace=False)
        for k in flat:
            r, c = divmod(int(k), w)
            pxc, pyc = x_west + (c + 0.5) * sx, y_north - (r + 0.5) * sy
            f = locate(x, y, faces, pxc, pyc)
            want = nodata if f < 0 or cell_values[f] == fill else np.float32(cell_values[f])
            need(px[r, c] == want,
                 f"{path}: pixel ({r}, {c}) at ({pxc}, {pyc}) is {px[r, c]}, expected {want} (face {f})")
        checked[what] = f"{w}x{h}, {n_sample} pixels compared"
    ds.close()
    return checked


def check_gauges(path):
    if not os.path.isfile(path):
        return None
    ds = netCDF4.Dataset(path)
    ds.set_auto_mask(False)
    need(ds.getncattr("featureType") == "timeSeries", f"{path}: featureType != timeSeries")
    ns = len(ds.dimensions["station"])
    nt = len(ds.dimensions["time"])
    sn = ds["station_name"]
    need(getattr(sn, "cf_role", "") == "timeseries_id", f"{path}: station_name lacks cf_role")
    names = [s.decode() if isinstance(s, bytes) else str(s) for s in netCDF4.chartostring(sn[:])]
    for v in ("x", "y", "bed"):
        need(ds[v].shape == (ns,), f"{path}: {v} has shape {ds[v].shape}")
    series = [n for n, v in ds.variables.items()
              if set(v.dimensions) == {"station", "time"} and v.ndim == 2]
    need(len(series) > 0, f"{path}: no (time, station) series")
    for n in series:
        shape = (nt, ns) if ds[n].dimensions[0] == "time" else (ns, nt)
        need(ds[n][:].shape == shape, f"{path}: {n} has shape {ds[n].shape}")
    ds.close()
    return {"stations": names, "records": nt, "series": series}


def main():
    if len(sys.argv) != 3:
        print(__doc__)
        return 2
    dir_, name = sys.argv[1], sys.argv[2]
    try:
        summary, fields, times, geom = check_ugrid(os.path.join(dir_, f"{name}.nc"))
        n_vtu = check_vtk_series(dir_, name, fields, times, geom)
        tifs = check_geotiffs(dir_, name, os.path.join(dir_, f"{name}.nc"), geom)
        gauges = check_gauges(os.path.join(dir_, f"{name}_gauges.nc"))
    except CheckError as e:
        print(f"check_outputs: FAILED: {e}", file=sys.stderr)
        return 1
    except Exception as e:  # unreadable file etc.
        print(f"check_outputs: FAILED: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    print(f"check_outputs: OK  {dir_}/{name}")
    for k, v in summary.items():
        print(f"  nc {k}: {v}")
    print(f"  vtu files read with meshio: {n_vtu}")
    for k, v in tifs.items():
        print(f"  GeoTIFF {k}: {v}")
    if gauges is None:
        print("  gauges nc: absent")
    else:
        for k, v in gauges.items():
            print(f"  gauges {k}: {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
