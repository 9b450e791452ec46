//! Output files of `lahar::output`, written for a small L-shaped mesh at UTM coordinates
//! (EPSG:32613, x0 = 641 500 m, y0 = 2 154 500 m) and read back with independent readers:
//! the netcdf crate and `ncdump` for the UGRID and gauge NetCDF files, vtkio for the `.vtu`
//! snapshots, the tiff decoder for the GeoTIFF maps, plain text parsing for `.pvd` and CSV,
//! and `tools/check_outputs.py` (netCDF4 + meshio) when Python has those modules.
//!
//! The files of the main test stay in `target/test-output/output_files/run/` for inspection:
//! `python3 tools/check_outputs.py target/test-output/output_files/run colima_test`.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use lahar::mesh::{CellLocator, Mesh, MeshSource};
use lahar::output::{
    write_map_geotiffs, FieldMeta, Gauge, GaugeRecorder, MaxMaps, Observer, OutputContext,
    OutputError, Snapshot, UgridNetcdf, VtkSeries, GEOTIFF_NODATA, MAP_FILL_VALUE,
};
use lahar::raster::Crs;
use netcdf::AttributeValue;

const X0: f64 = 641_500.0;
const Y0: f64 = 2_154_500.0;
const DX: f64 = 10.0;
const NX: usize = 8;
const NY: usize = 6;
/// The top-right HOLE × HOLE squares are left out (an L-shaped mesh).
const HOLE: usize = 2;
const NAME: &str = "colima_test";
const EPSG: u32 = 32613;
const FIELDS: [FieldMeta; 3] = [
    FieldMeta {
        name: "h",
        long_name: "flow depth",
        units: "m",
        standard_name: None,
    },
    FieldMeta {
        name: "speed",
        long_name: "depth-averaged flow speed",
        units: "m s-1",
        standard_name: None,
    },
    FieldMeta {
        name: "eta",
        long_name: "flow surface elevation",
        units: "m",
        standard_name: Some("surface_altitude"),
    },
];
const TIMES: [f64; 3] = [0.0, 12.5, 30.125];
const STEPS: [u64; 3] = [0, 100, 241];
const THRESHOLD: f64 = 1e-3;
const RESOLUTION: f64 = 2.5;

fn out_dir(test: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("target")
        .join("test-output")
        .join("output_files")
        .join(test);
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

/// Structured triangulated rectangle NX × NY of DX squares with a HOLE × HOLE notch at the
/// top right; unused nodes are dropped. Diagonals alternate.
fn l_mesh() -> Mesh {
    let in_hole = |i: usize, j: usize| i >= NX - HOLE && j >= NY - HOLE;
    let mut id = vec![usize::MAX; (NX + 1) * (NY + 1)];
    let mut nodes = Vec::new();
    let mut node = |i: usize, j: usize, nodes: &mut Vec<[f64; 3]>| {
        let k = j * (NX + 1) + i;
        if id[k] == usize::MAX {
            id[k] = nodes.len();
            nodes.push([X0 + i as f64 * DX, Y0 + j as f64 * DX, 0.0]);
        }
        id[k]
    };
    let mut tris = Vec::new();
    for j in 0..NY {
        for i in 0..NX {
            if in_hole(i, j) {
                continue;
            }
            let a = node(i, j, &mut nodes);
            let b = node(i + 1, j, &mut nodes);
            let c = node(i + 1, j + 1, &mut nodes);
            let d = node(i, j + 1, &mut nodes);
            let tag = tris.len() as u64 + 1;
            if (i + j) % 2 == 0 {
                tris.push(([a, b, c], tag));
                tris.push(([a, c, d], tag + 1));
            } else {
                tris.push(([a, b, d], tag));
                tris.push(([b, c, d], tag + 1));
            }
        }
    }
    let (mesh, _) = Mesh::build(&MeshSource::new("l_mesh", nodes, tris, vec![])).unwrap();
    assert_eq!(mesh.n_cells(), 2 * (NX * NY - HOLE * HOLE));
    mesh
}

fn bed_of(mesh: &Mesh) -> Vec<f64> {
    (0..mesh.n_cells())
        .map(|c| {
            let p = mesh.centroid_world(c);
            1200.0 - 0.05 * (p[0] - X0) + 0.01 * (p[1] - Y0)
        })
        .collect()
}

/// Field values of snapshot `s`: non-round numbers so that a lossy write would show.
fn snapshot_values(mesh: &Mesh, bed: &[f64], s: usize) -> Vec<Vec<f64>> {
    let n = mesh.n_cells();
    let h: Vec<f64> = (0..n)
        .map(|c| {
            if c < 10 * (s + 1) {
                0.5 + 0.013 * c as f64 + s as f64 / 3.0
            } else {
                0.0
            }
        })
        .collect();
    let speed: Vec<f64> = (0..n)
        .map(|c| (c as f64 + 1.0).sqrt() * 0.7 + s as f64 * 0.1)
        .collect();
    let eta: Vec<f64> = (0..n).map(|c| bed[c] + h[c]).collect();
    vec![h, speed, eta]
}

fn ctx<'a>(mesh: &'a Mesh, crs: &'a Crs, bed: &'a [f64], dir: &'a Path) -> OutputContext<'a> {
    OutputContext {
        mesh,
        crs,
        bed,
        name: NAME,
        dir,
        fields: &FIELDS,
    }
}

fn gauges(mesh: &Mesh) -> Vec<Gauge> {
    let c0 = mesh.centroid_world(0);
    vec![
        Gauge {
            name: "G1 centroid".into(),
            x: c0[0],
            y: c0[1],
        },
        Gauge {
            name: "G2".into(),
            x: X0 + 33.3,
            y: Y0 + 21.7,
        },
    ]
}

fn attr_str(v: &netcdf::Variable, name: &str) -> String {
    match v.attribute_value(name) {
        Some(Ok(AttributeValue::Str(s))) => s,
        other => panic!("{}:{name} is not a string: {other:?}", v.name()),
    }
}

fn global_str(f: &netcdf::File, name: &str) -> String {
    match f.attribute(name).map(|a| a.value()) {
        Some(Ok(AttributeValue::Str(s))) => s,
        other => panic!("global {name} is not a string: {other:?}"),
    }
}

/// Everything the main test writes, kept for the checks.
struct Run {
    dir: PathBuf,
    mesh: Mesh,
    bed: Vec<f64>,
    values: Vec<Vec<Vec<f64>>>,
    maps: MaxMaps,
    gauge_cells: Vec<usize>,
}

fn write_run(dir: &Path) -> Run {
    let mesh = l_mesh();
    let bed = bed_of(&mesh);
    let crs = Crs {
        epsg: Some(EPSG),
        wkt: None,
    };
    let c = ctx(&mesh, &crs, &bed, dir);
    let locator = CellLocator::new(&mesh);
    let mut vtk = VtkSeries::new(&c).unwrap();
    let mut ugrid = UgridNetcdf::new(&c).unwrap();
    let mut rec = GaugeRecorder::new(&c, gauges(&mesh), &locator).unwrap();
    let gauge_cells = rec.cells().to_vec();
    let mut maps = MaxMaps::new(mesh.n_cells(), THRESHOLD);
    let mut all = Vec::new();
    for s in 0..3 {
        let v = snapshot_values(&mesh, &bed, s);
        let slices: Vec<&[f64]> = v.iter().map(|x| x.as_slice()).collect();
        maps.update(TIMES[s], &v[0], &v[1]);
        let snap = Snapshot {
            time: TIMES[s],
            step: STEPS[s],
            values: &slices,
        };
        vtk.snapshot(&snap).unwrap();
        ugrid.snapshot(&snap).unwrap();
        rec.snapshot(&snap).unwrap();
        // a second record at the same time is ignored
        rec.record(TIMES[s], &slices).unwrap();
        all.push(v);
    }
    assert_eq!(ugrid.n_records(), 3);
    assert_eq!(rec.n_records(), 3);
    vtk.finish(&maps).unwrap();
    ugrid.finish(&maps).unwrap();
    rec.finish(&maps).unwrap();
    let tifs = write_map_geotiffs(&c, &maps, RESOLUTION).unwrap();
    assert_eq!(tifs.len(), 3);
    Run {
        dir: dir.to_path_buf(),
        mesh,
        bed,
        values: all,
        maps,
        gauge_cells,
    }
}

#[test]
fn written_files_read_back() {
    let dir = out_dir("run");
    let run = write_run(&dir);
    check_ugrid(&run);
    check_ncdump(&run);
    check_vtk(&run);
    check_geotiff(&run);
    check_gauges_csv(&run);
    check_gauges_nc(&run);
    check_no_tmp(&run.dir);
    check_python(&run.dir);
}

fn check_ugrid(run: &Run) {
    let mesh = &run.mesh;
    let f = netcdf::open(run.dir.join(format!("{NAME}.nc"))).unwrap();
    assert_eq!(f.dimension_len("mesh2d_nFaces"), Some(mesh.n_cells()));
    assert_eq!(f.dimension_len("mesh2d_nNodes"), Some(mesh.n_nodes()));
    assert_eq!(f.dimension_len("mesh2d_nEdges"), Some(mesh.n_edges()));
    assert_eq!(f.dimension_len("time"), Some(3));
    assert!(f.dimension("time").unwrap().is_unlimited());
    assert_eq!(global_str(&f, "Conventions"), "CF-1.8 UGRID-1.0");
    for g in ["title", "source", "history"] {
        assert!(!global_str(&f, g).is_empty(), "global {g}");
    }
    let topo = f.variable("mesh2d").unwrap();
    assert_eq!(attr_str(&topo, "cf_role"), "mesh_topology");
    assert!(matches!(
        topo.attribute_value("topology_dimension"),
        Some(Ok(AttributeValue::Int(2)))
    ));
    assert_eq!(
        attr_str(&topo, "node_coordinates"),
        "mesh2d_node_x mesh2d_node_y"
    );
    assert_eq!(
        attr_str(&topo, "face_node_connectivity"),
        "mesh2d_face_nodes"
    );
    assert_eq!(
        attr_str(&topo, "face_coordinates"),
        "mesh2d_face_x mesh2d_face_y"
    );
    // face coordinates = centroids in world coordinates, to 1e-9 m
    let fx: Vec<f64> = f.variable("mesh2d_face_x").unwrap().get_values(..).unwrap();
    let fy: Vec<f64> = f.variable("mesh2d_face_y").unwrap().get_values(..).unwrap();
    let mut err = 0.0f64;
    for c in 0..mesh.n_cells() {
        let w = mesh.centroid_world(c);
        err = err.max((fx[c] - w[0]).abs()).max((fy[c] - w[1]).abs());
    }
    println!("max |face coordinate - centroid| = {err:.3e} m");
    assert!(err <= 1e-9, "face coordinates off by {err} m");
    let nx: Vec<f64> = f.variable("mesh2d_node_x").unwrap().get_values(..).unwrap();
    for (k, p) in mesh.nodes.iter().enumerate() {
        assert_eq!(nx[k], mesh.to_world(*p)[0]);
    }
    let fnodes_var = f.variable("mesh2d_face_nodes").unwrap();
    assert_eq!(attr_str(&fnodes_var, "cf_role"), "face_node_connectivity");
    assert!(matches!(
        fnodes_var.attribute_value("start_index"),
        Some(Ok(AttributeValue::Int(0)))
    ));
    let fnodes: Vec<i32> = fnodes_var.get_values(..).unwrap();
    let expect: Vec<i32> = mesh
        .triangles
        .iter()
        .flat_map(|t| t.iter().map(|&n| n as i32))
        .collect();
    assert_eq!(fnodes, expect);
    // time and fields round-trip exactly
    let t: Vec<f64> = f.variable("time").unwrap().get_values(..).unwrap();
    assert_eq!(t, TIMES.to_vec());
    let tv = f.variable("time").unwrap();
    assert!(attr_str(&tv, "units").contains(" since "));
    for (k, meta) in FIELDS.iter().enumerate() {
        let v = f.variable(meta.name).unwrap();
        assert_eq!(attr_str(&v, "mesh"), "mesh2d");
        assert_eq!(attr_str(&v, "location"), "face");
        assert_eq!(attr_str(&v, "units"), meta.units);
        assert_eq!(attr_str(&v, "grid_mapping"), "crs");
        match meta.standard_name {
            Some(s) => assert_eq!(attr_str(&v, "standard_name"), s),
            None => assert!(v.attribute("standard_name").is_none()),
        }
        for s in 0..3 {
            let got: Vec<f64> = v.get_values((s, ..)).unwrap();
            assert_eq!(got, run.values[s][k], "{} record {s}", meta.name);
        }
    }
    let bed: Vec<f64> = f.variable("bed").unwrap().get_values(..).unwrap();
    assert_eq!(bed, run.bed);
    // max maps: NaN arrival → fill value
    let md: Vec<f64> = f.variable("max_depth").unwrap().get_values(..).unwrap();
    assert_eq!(md, run.maps.max_depth);
    let at: Vec<f64> = f.variable("arrival_time").unwrap().get_values(..).unwrap();
    let mut never = 0;
    for (c, &a) in at.iter().enumerate() {
        if run.maps.arrival_time[c].is_nan() {
            assert_eq!(a, MAP_FILL_VALUE);
            never += 1;
        } else {
            assert_eq!(a, run.maps.arrival_time[c]);
        }
    }
    assert!(never > 0 && never < mesh.n_cells(), "test needs both cases");
    assert_eq!(at[0], 0.0);
    assert_eq!(at[15], 12.5);
    let atv = f.variable("arrival_time").unwrap();
    assert!(matches!(
        atv.attribute_value("depth_threshold"),
        Some(Ok(AttributeValue::Double(x))) if x == THRESHOLD
    ));
    let crs = f.variable("crs").unwrap();
    assert_eq!(attr_str(&crs, "epsg_code"), "EPSG:32613");
    assert_eq!(attr_str(&crs, "grid_mapping_name"), "transverse_mercator");
    assert!(attr_str(&crs, "crs_wkt").contains("UTM zone 13N"));
}

fn check_ncdump(run: &Run) {
    let path = run.dir.join(format!("{NAME}.nc"));
    match Command::new("ncdump").arg("-h").arg(&path).output() {
        Ok(out) => {
            assert!(out.status.success(), "ncdump -h failed: {out:?}");
            let s = String::from_utf8_lossy(&out.stdout);
            assert!(s.contains("mesh2d:cf_role = \"mesh_topology\""), "{s}");
            assert!(s.contains("time = UNLIMITED ; // (3 currently)"), "{s}");
        }
        Err(e) => eprintln!(
            "\n*** SKIPPED: ncdump not runnable ({e}); the ncdump check did not run ***\n"
        ),
    }
}

fn check_vtk(run: &Run) {
    use vtkio::model::{Attribute, DataSet, IOBuffer, Piece, Vtk};
    let pvd = fs::read_to_string(run.dir.join(format!("{NAME}.pvd"))).unwrap();
    let mut listed = Vec::new();
    for line in pvd.lines().filter(|l| l.contains("<DataSet")) {
        let attr = |k: &str| {
            let start = line.find(&format!("{k}=\"")).unwrap() + k.len() + 2;
            let end = start + line[start..].find('"').unwrap();
            line[start..end].to_string()
        };
        listed.push((attr("timestep").parse::<f64>().unwrap(), attr("file")));
    }
    assert_eq!(listed.len(), 3, "{pvd}");
    for (s, (t, file)) in listed.iter().enumerate() {
        assert_eq!(*t, TIMES[s]);
        assert_eq!(*file, format!("{NAME}_{s:04}.vtu"));
        assert!(run.dir.join(file).is_file(), "{file} missing");
    }
    // parse the last snapshot back
    let vtk = Vtk::import(run.dir.join(&listed[2].1)).unwrap();
    let DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
        panic!("not an UnstructuredGrid")
    };
    let Piece::Inline(piece) = &pieces[0] else {
        panic!("piece not inline")
    };
    assert_eq!(piece.cells.num_cells(), run.mesh.n_cells());
    assert_eq!(piece.num_points(), run.mesh.n_nodes());
    let IOBuffer::F64(pts) = &piece.points else {
        panic!("points are not Float64")
    };
    for (k, p) in run.mesh.nodes.iter().enumerate() {
        let w = run.mesh.to_world(*p);
        assert_eq!(
            [pts[3 * k], pts[3 * k + 1], pts[3 * k + 2]],
            [w[0], w[1], 0.0]
        );
    }
    let find = |name: &str| -> Vec<f64> {
        for a in &piece.data.cell {
            if let Attribute::DataArray(d) = a {
                if d.name == name {
                    if let IOBuffer::F64(v) = &d.data {
                        return v.clone();
                    }
                }
            }
        }
        panic!("cell field {name} missing")
    };
    assert_eq!(find("h"), run.values[2][0]);
    assert_eq!(find("eta"), run.values[2][2]);
    assert_eq!(find("bed"), run.bed);
    let max = Vtk::import(run.dir.join(format!("{NAME}_max.vtu"))).unwrap();
    let DataSet::UnstructuredGrid { pieces, .. } = max.data else {
        panic!()
    };
    let Piece::Inline(p) = &pieces[0] else {
        panic!()
    };
    assert_eq!(p.cells.num_cells(), run.mesh.n_cells());
}

fn check_geotiff(run: &Run) {
    use tiff::decoder::{Decoder, DecodingResult};
    use tiff::tags::Tag;
    let mesh = &run.mesh;
    let locator = CellLocator::new(mesh);
    let (ncols, nrows) = (
        (NX as f64 * DX / RESOLUTION) as usize,
        (NY as f64 * DX / RESOLUTION) as usize,
    );
    let y_north = Y0 + NY as f64 * DX;
    for (what, values) in [
        ("max_depth", &run.maps.max_depth),
        ("max_speed", &run.maps.max_speed),
        ("arrival_time", &run.maps.arrival_time),
    ] {
        let path = run.dir.join(format!("{NAME}_{what}.tif"));
        let mut d = Decoder::new(fs::File::open(&path).unwrap()).unwrap();
        assert_eq!(d.dimensions().unwrap(), (ncols as u32, nrows as u32));
        assert_eq!(
            d.get_tag_f64_vec(Tag::ModelPixelScaleTag).unwrap(),
            vec![RESOLUTION, RESOLUTION, 0.0]
        );
        assert_eq!(
            d.get_tag_f64_vec(Tag::ModelTiepointTag).unwrap(),
            vec![0.0, 0.0, 0.0, X0, y_north, 0.0]
        );
        let keys = d.get_tag_u16_vec(Tag::GeoKeyDirectoryTag).unwrap();
        assert_eq!(&keys[..4], &[1, 1, 0, 3]);
        assert_eq!(
            &keys[4..],
            &[1024, 0, 1, 1, 1025, 0, 1, 1, 3072, 0, 1, EPSG as u16]
        );
        assert_eq!(d.get_tag_ascii_string(Tag::GdalNodata).unwrap(), "-9999");
        let DecodingResult::F32(px) = d.read_image().unwrap() else {
            panic!("{what}: not float32")
        };
        assert_eq!(px.len(), ncols * nrows);
        let (mut outside, mut inside) = (0, 0);
        for r in 0..nrows {
            for c in 0..ncols {
                let x = X0 + (c as f64 + 0.5) * RESOLUTION;
                let y = y_north - (r as f64 + 0.5) * RESOLUTION;
                let expect = match locator.locate(mesh, x, y) {
                    Some(k) if values[k].is_finite() => {
                        inside += 1;
                        values[k] as f32
                    }
                    Some(_) => GEOTIFF_NODATA,
                    None => {
                        outside += 1;
                        GEOTIFF_NODATA
                    }
                };
                assert_eq!(px[r * ncols + c], expect, "{what} pixel ({r}, {c})");
            }
        }
        // the notch: HOLE × HOLE squares of (DX / RESOLUTION)² pixels
        let hole_px = (HOLE as f64 * DX / RESOLUTION).powi(2) as usize;
        assert_eq!(outside, hole_px, "{what}");
        assert!(inside > 0);
        // one explicit pixel: the centre of the south-west square's first triangle
        let k = locator.locate(mesh, X0 + 6.25, Y0 + 1.25).unwrap();
        let v = px[(nrows - 1) * ncols + 2];
        if values[k].is_finite() {
            assert_eq!(v, values[k] as f32);
        }
    }
}

fn check_gauges_csv(run: &Run) {
    let csv = fs::read_to_string(run.dir.join("gauges.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(
        lines[0],
        "time [s],gauge,x [m],y [m],cell,h [m],speed [m s-1],eta [m]"
    );
    let g = gauges(&run.mesh);
    assert_eq!(lines.len(), 1 + 3 * g.len());
    assert_eq!(run.gauge_cells[0], 0, "G1 sits at the centroid of cell 0");
    for s in 0..3 {
        for (i, gauge) in g.iter().enumerate() {
            let cols: Vec<&str> = lines[1 + s * g.len() + i].split(',').collect();
            assert_eq!(cols.len(), 5 + FIELDS.len());
            assert_eq!(cols[0].parse::<f64>().unwrap(), TIMES[s]);
            assert_eq!(cols[1], gauge.name);
            assert_eq!(cols[2].parse::<f64>().unwrap(), gauge.x);
            assert_eq!(cols[3].parse::<f64>().unwrap(), gauge.y);
            let cell: usize = cols[4].parse().unwrap();
            assert_eq!(cell, run.gauge_cells[i]);
            for k in 0..FIELDS.len() {
                assert_eq!(
                    cols[5 + k].parse::<f64>().unwrap(),
                    run.values[s][k][cell],
                    "row {s}/{i} field {k}"
                );
            }
        }
    }
}

fn check_gauges_nc(run: &Run) {
    let f = netcdf::open(run.dir.join(format!("{NAME}_gauges.nc"))).unwrap();
    assert_eq!(global_str(&f, "featureType"), "timeSeries");
    assert_eq!(f.dimension_len("station"), Some(2));
    assert_eq!(f.dimension_len("time"), Some(3));
    let sn = f.variable("station_name").unwrap();
    assert_eq!(attr_str(&sn, "cf_role"), "timeseries_id");
    let raw = sn.get_raw_values(..).unwrap();
    let strlen = f.dimension_len("name_strlen").unwrap();
    let g = gauges(&run.mesh);
    for (i, gauge) in g.iter().enumerate() {
        let name: Vec<u8> = raw[i * strlen..(i + 1) * strlen]
            .iter()
            .copied()
            .take_while(|&b| b != 0)
            .collect();
        assert_eq!(String::from_utf8(name).unwrap(), gauge.name);
    }
    let x: Vec<f64> = f.variable("x").unwrap().get_values(..).unwrap();
    assert_eq!(x, g.iter().map(|g| g.x).collect::<Vec<_>>());
    let t: Vec<f64> = f.variable("time").unwrap().get_values(..).unwrap();
    assert_eq!(t, TIMES.to_vec());
    for (k, meta) in FIELDS.iter().enumerate() {
        let v: Vec<f64> = f.variable(meta.name).unwrap().get_values(..).unwrap();
        for (i, &cell) in run.gauge_cells.iter().enumerate() {
            for s in 0..3 {
                assert_eq!(v[s * 2 + i], run.values[s][k][cell]);
            }
        }
    }
}

fn check_no_tmp(dir: &Path) {
    let tmps: Vec<_> = fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .map(|e| e.file_name())
        .collect();
    assert!(tmps.is_empty(), "temporary files left: {tmps:?}");
}

fn check_python(dir: &Path) {
    let have = Command::new("python3")
        .args(["-c", "import netCDF4, meshio, numpy"])
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    if !have {
        eprintln!("\n*** SKIPPED: python3 with netCDF4, meshio, numpy not available; tools/check_outputs.py did not run ***\n");
        return;
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/check_outputs.py");
    let out = Command::new("python3")
        .arg(script)
        .arg(dir)
        .arg(NAME)
        .output()
        .unwrap();
    println!("{}", String::from_utf8_lossy(&out.stdout));
    assert!(
        out.status.success(),
        "check_outputs.py failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn gauge_outside_the_mesh_is_an_error_naming_it() {
    let dir = out_dir("gauge_outside");
    let mesh = l_mesh();
    let bed = bed_of(&mesh);
    let crs = Crs::default();
    let c = ctx(&mesh, &crs, &bed, &dir);
    let locator = CellLocator::new(&mesh);
    // inside the bounding box, in the notch
    let (x, y) = (X0 + NX as f64 * DX - 5.0, Y0 + NY as f64 * DX - 5.0);
    let mut g = gauges(&mesh);
    g.push(Gauge {
        name: "in_the_notch".into(),
        x,
        y,
    });
    let err = GaugeRecorder::new(&c, g, &locator).unwrap_err();
    assert!(matches!(err, OutputError::GaugeOutsideMesh { .. }));
    let msg = err.to_string();
    println!("{msg}");
    assert!(msg.contains("in_the_notch"), "{msg}");
    assert!(
        msg.contains(&format!("{x:.3}")) && msg.contains(&format!("{y:.3}")),
        "{msg}"
    );
}

#[test]
fn unwritable_output_dir_is_a_clear_error() {
    let base = out_dir("unwritable");
    // a regular file where a folder is expected: no one (not even root) can create in it
    let blocker = base.join("not_a_dir");
    fs::write(&blocker, b"x").unwrap();
    let dir = blocker.join("out");
    let mesh = l_mesh();
    let bed = bed_of(&mesh);
    let crs = Crs::default();
    let c = ctx(&mesh, &crs, &bed, &dir);
    let locator = CellLocator::new(&mesh);
    let dir_s = dir.display().to_string();
    let errors = [
        VtkSeries::new(&c).unwrap_err().to_string(),
        UgridNetcdf::new(&c).unwrap_err().to_string(),
        GaugeRecorder::new(&c, gauges(&mesh), &locator)
            .unwrap_err()
            .to_string(),
        write_map_geotiffs(&c, &MaxMaps::new(mesh.n_cells(), 0.1), 5.0)
            .unwrap_err()
            .to_string(),
    ];
    for e in &errors {
        println!("{e}");
        assert!(
            e.contains(&dir_s) && e.contains("create output directory"),
            "{e}"
        );
    }
}

#[test]
fn bad_snapshots_are_errors() {
    let dir = out_dir("bad_snapshots");
    let mesh = l_mesh();
    let bed = bed_of(&mesh);
    let crs = Crs::default();
    let c = ctx(&mesh, &crs, &bed, &dir);
    let mut ugrid = UgridNetcdf::new(&c).unwrap();
    let mut vtk = VtkSeries::new(&c).unwrap();
    let v = snapshot_values(&mesh, &bed, 0);
    let two: Vec<&[f64]> = v[..2].iter().map(|x| x.as_slice()).collect();
    let snap = Snapshot {
        time: 1.0,
        step: 1,
        values: &two,
    };
    for o in [&mut ugrid as &mut dyn Observer, &mut vtk] {
        let e = o.snapshot(&snap).unwrap_err();
        assert!(
            matches!(
                e,
                OutputError::Shape {
                    expected: 3,
                    got: 2,
                    ..
                }
            ),
            "{e}"
        );
    }
    let short = [&v[0][..5], &v[1][..], &v[2][..]];
    let e = ugrid
        .snapshot(&Snapshot {
            time: 1.0,
            step: 1,
            values: &short,
        })
        .unwrap_err();
    assert!(e.to_string().contains("field `h`"), "{e}");
    let all: Vec<&[f64]> = v.iter().map(|x| x.as_slice()).collect();
    let ok = Snapshot {
        time: 2.0,
        step: 2,
        values: &all,
    };
    ugrid.snapshot(&ok).unwrap();
    let e = ugrid.snapshot(&ok).unwrap_err();
    assert!(matches!(e, OutputError::TimeNotIncreasing { .. }), "{e}");
    // a field name the file reserves
    let clash = [FieldMeta {
        name: "bed",
        long_name: "x",
        units: "1",
        standard_name: None,
    }];
    let c2 = OutputContext {
        fields: &clash,
        ..c
    };
    assert!(UgridNetcdf::new(&c2).is_err());
}

#[test]
fn netcdf_is_readable_during_the_run_and_after_a_crash() {
    let dir = out_dir("crash");
    let mesh = l_mesh();
    let bed = bed_of(&mesh);
    let crs = Crs::default();
    let c = ctx(&mesh, &crs, &bed, &dir);
    let path = dir.join(format!("{NAME}.nc"));
    // an older file of another run is replaced, not appended to
    fs::write(&path, b"stale").unwrap();
    let mut ugrid = UgridNetcdf::new(&c).unwrap();
    let mut written = Vec::new();
    for s in 0..2 {
        let v = snapshot_values(&mesh, &bed, s);
        let slices: Vec<&[f64]> = v.iter().map(|x| x.as_slice()).collect();
        ugrid
            .snapshot(&Snapshot {
                time: TIMES[s],
                step: STEPS[s],
                values: &slices,
            })
            .unwrap();
        written.push(v);
        // a reader opening the file while the writer holds it sees every record so far
        let f = netcdf::open(&path).unwrap();
        assert_eq!(f.dimension_len("time"), Some(s + 1));
        let h: Vec<f64> = f.variable("h").unwrap().get_values((s, ..)).unwrap();
        assert_eq!(h, written[s][0]);
    }
    // "crash": the writer disappears without finish or close
    std::mem::forget(ugrid);
    let f = netcdf::open(&path).unwrap();
    assert_eq!(f.dimension_len("time"), Some(2));
    let t: Vec<f64> = f.variable("time").unwrap().get_values(..).unwrap();
    assert_eq!(t, TIMES[..2].to_vec());
    for (k, meta) in FIELDS.iter().enumerate() {
        for (s, w) in written.iter().enumerate() {
            let got: Vec<f64> = f.variable(meta.name).unwrap().get_values((s, ..)).unwrap();
            assert_eq!(got, w[k]);
        }
    }
    // no CRS known: no crs variable, no grid_mapping
    assert!(f.variable("crs").is_none());
    assert!(f.variable("h").unwrap().attribute("grid_mapping").is_none());
}
