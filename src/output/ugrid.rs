//! UGRID-1.0 / CF-1.8 NetCDF time series of the cell fields (`<dir>/<name>.nc`).
//!
//! Layout (classic 64-bit-offset format, readable by every NetCDF tool; QGIS reads it as a
//! mesh layer, xarray/uxarray as an unstructured grid):
//!
//! * `mesh2d` — the mesh topology variable (`cf_role = "mesh_topology"`,
//!   `topology_dimension = 2`), pointing at
//! * `mesh2d_node_x/_y(mesh2d_nNodes)` — node world coordinates (m),
//! * `mesh2d_face_nodes(mesh2d_nFaces, mesh2d_nMax_face_nodes)` — triangles, anticlockwise,
//!   `start_index = 0`,
//! * `mesh2d_edge_nodes(mesh2d_nEdges, Two)` — edges (`start_index = 0`),
//! * `mesh2d_face_x/_y(mesh2d_nFaces)` — face centroids (world coordinates),
//! * `mesh2d_face_area(mesh2d_nFaces)` — cell areas (m²);
//! * `time(time)` — unlimited record dimension, [`TIME_UNITS`](super::TIME_UNITS);
//! * one `(time, mesh2d_nFaces)` double variable per [`FieldMeta`] and a static `bed`;
//! * `max_depth`, `max_speed`, `arrival_time` — defined at creation (all fill values), written
//!   at [`Observer::finish`]; fill value [`MAP_FILL_VALUE`] where a cell was never reached;
//! * `crs` — grid mapping (EPSG code, WKT, and the CF transverse-Mercator parameters for the
//!   WGS 84 / UTM codes 32601–32660, 32701–32760), when the CRS is known; every data
//!   variable then has `grid_mapping = "crs"`.
//!
//! The file is created fresh at run start (an older one is removed), one record is appended
//! per snapshot and the file is synced after each, so it can be read during the run and is
//! valid after a crash. The classic format keeps its record count in the header, so a crash
//! mid-record loses at most that record.

use std::fs;
use std::path::{Path, PathBuf};

use netcdf::{AttributeValue, FileMut, Options};

use super::{
    check_context, check_time, check_values, ensure_dir, source_attribute, utc_now_iso, FieldMeta,
    MaxMaps, Observer, OutputContext, OutputError, Snapshot, MAP_FILL_VALUE, TIME_COMMENT,
    TIME_UNITS,
};
use crate::raster::Crs;

/// Names used by the file itself; fields may not take them.
const RESERVED: &[&str] = &[
    "mesh2d",
    "mesh2d_node_x",
    "mesh2d_node_y",
    "mesh2d_face_x",
    "mesh2d_face_y",
    "mesh2d_face_nodes",
    "mesh2d_edge_nodes",
    "mesh2d_face_area",
    "time",
    "bed",
    "crs",
    "max_depth",
    "max_speed",
    "arrival_time",
];

/// Map a netcdf result to an [`OutputError`] naming the file and the action.
pub(crate) fn nc<T>(r: netcdf::Result<T>, path: &Path, action: &str) -> Result<T, OutputError> {
    r.map_err(|e| OutputError::netcdf(path, action, e))
}

/// Put several attributes on a variable.
pub(crate) fn put_attrs(
    var: &mut netcdf::VariableMut,
    attrs: Vec<(&str, AttributeValue)>,
    path: &Path,
) -> Result<(), OutputError> {
    for (k, v) in attrs {
        let name = var.name();
        nc(
            var.put_attribute(k, v),
            path,
            &format!("setting attribute {name}:{k}"),
        )?;
    }
    Ok(())
}

/// Attributes shared by the data variables of a file: units, names, grid mapping.
pub(crate) fn meta_attrs(
    long_name: &str,
    units: &str,
    standard_name: Option<&str>,
    has_crs: bool,
) -> Vec<(&'static str, AttributeValue)> {
    let mut a: Vec<(&'static str, AttributeValue)> =
        vec![("long_name", long_name.into()), ("units", units.into())];
    if let Some(s) = standard_name {
        a.push(("standard_name", s.into()));
    }
    if has_crs {
        a.push(("grid_mapping", "crs".into()));
    }
    a
}

/// UTM zone and hemisphere of a WGS 84 / UTM EPSG code.
fn wgs84_utm_zone(epsg: u32) -> Option<(u32, bool)> {
    match epsg {
        32601..=32660 => Some((epsg - 32600, true)),
        32701..=32760 => Some((epsg - 32700, false)),
        _ => None,
    }
}

/// OGC WKT 1 of a WGS 84 / UTM zone.
fn wgs84_utm_wkt(epsg: u32, zone: u32, north: bool) -> String {
    let cm = -183 + 6 * zone as i32;
    format!(
        "PROJCS[\"WGS 84 / UTM zone {zone}{h}\",GEOGCS[\"WGS 84\",DATUM[\"WGS_1984\",SPHEROID[\"WGS 84\",6378137,298.257223563,AUTHORITY[\"EPSG\",\"7030\"]],AUTHORITY[\"EPSG\",\"6326\"]],PRIMEM[\"Greenwich\",0,AUTHORITY[\"EPSG\",\"8901\"]],UNIT[\"degree\",0.0174532925199433,AUTHORITY[\"EPSG\",\"9122\"]],AUTHORITY[\"EPSG\",\"4326\"]],PROJECTION[\"Transverse_Mercator\"],PARAMETER[\"latitude_of_origin\",0],PARAMETER[\"central_meridian\",{cm}],PARAMETER[\"scale_factor\",0.9996],PARAMETER[\"false_easting\",500000],PARAMETER[\"false_northing\",{fn_}],UNIT[\"metre\",1,AUTHORITY[\"EPSG\",\"9001\"]],AXIS[\"Easting\",EAST],AXIS[\"Northing\",NORTH],AUTHORITY[\"EPSG\",\"{epsg}\"]]",
        h = if north { "N" } else { "S" },
        fn_ = if north { 0 } else { 10_000_000 },
    )
}

/// Define the scalar `crs` grid-mapping variable when anything is known about the CRS.
/// Returns whether it was defined (and data variables should reference it).
pub(crate) fn define_crs(file: &mut FileMut, crs: &Crs, path: &Path) -> Result<bool, OutputError> {
    if crs.epsg.is_none() && crs.wkt.is_none() {
        return Ok(false);
    }
    let mut attrs: Vec<(&str, AttributeValue)> =
        vec![("long_name", "coordinate reference system".into())];
    let utm = crs.epsg.and_then(|e| wgs84_utm_zone(e).map(|z| (e, z)));
    if let Some((_, (zone, north))) = utm {
        attrs.extend([
            ("grid_mapping_name", "transverse_mercator".into()),
            (
                "longitude_of_central_meridian",
                f64::from(-183 + 6 * zone as i32).into(),
            ),
            ("latitude_of_projection_origin", 0.0f64.into()),
            ("scale_factor_at_central_meridian", 0.9996f64.into()),
            ("false_easting", 500_000.0f64.into()),
            (
                "false_northing",
                (if north { 0.0f64 } else { 10_000_000.0 }).into(),
            ),
            ("semi_major_axis", 6_378_137.0f64.into()),
            ("inverse_flattening", 298.257_223_563f64.into()),
        ]);
    }
    let wkt = crs
        .wkt
        .clone()
        .or_else(|| utm.map(|(e, (z, n))| wgs84_utm_wkt(e, z, n)));
    if let Some(w) = wkt {
        attrs.push(("crs_wkt", w.clone().into()));
        attrs.push(("spatial_ref", w.into()));
    }
    if let Some(e) = crs.epsg {
        attrs.push(("epsg", (e as i32).into()));
        attrs.push(("epsg_code", format!("EPSG:{e}").into()));
    }
    let mut v = nc(file.add_variable::<i32>("crs", &[]), path, "defining crs")?;
    put_attrs(&mut v, attrs, path)?;
    Ok(true)
}

/// Global attributes of every file written here.
pub(crate) fn global_attrs(
    file: &mut FileMut,
    conventions: &str,
    title: &str,
    path: &Path,
) -> Result<(), OutputError> {
    let history = format!("{} created by {}", utc_now_iso(), source_attribute());
    for (k, v) in [
        ("Conventions", conventions.to_string()),
        ("title", title.to_string()),
        ("source", source_attribute()),
        ("history", history),
    ] {
        nc(
            file.add_attribute(k, v),
            path,
            &format!("setting global attribute {k}"),
        )?;
    }
    Ok(())
}

/// Define a `time(time)` coordinate variable.
pub(crate) fn define_time(file: &mut FileMut, path: &Path) -> Result<(), OutputError> {
    let mut v = nc(
        file.add_variable::<f64>("time", &["time"]),
        path,
        "defining time",
    )?;
    put_attrs(
        &mut v,
        vec![
            ("standard_name", "time".into()),
            ("long_name", "model time".into()),
            ("units", TIME_UNITS.into()),
            ("calendar", "standard".into()),
            ("axis", "T".into()),
            ("comment", TIME_COMMENT.into()),
        ],
        path,
    )
}

/// The UGRID NetCDF writer.
pub struct UgridNetcdf {
    path: PathBuf,
    file: Option<FileMut>,
    fields: Vec<FieldMeta>,
    n_cells: usize,
    n_records: usize,
    last_time: Option<f64>,
    balance: Option<BalanceLayout>,
}

/// Layout of the optional mass-balance time series of a [`UgridNetcdf`] file: one set of
/// variables per phase (names: ASCII letters, digits, `_`), each boundary tag a `boundary`
/// coordinate value:
///
/// * `boundary_name(boundary, boundary_strlen)` — the boundary tags (char);
/// * `volume_<phase>(time)` — volume of the phase in the domain (m³);
/// * `boundary_inflow_<phase>(time, boundary)` — cumulative volume that entered through each
///   boundary tag since t = 0, positive into the domain (m³);
/// * `clipped_volume_<phase>(time)` — cumulative volume added by clipping round-off
///   negative thicknesses (m³);
/// * `balance_error_<phase>(time)` — (volume − initial − Σ inflow − clipped) / scale, with
///   scale = max(initial volume, volume, Σ |inflow|) (1).
#[derive(Debug, Clone, PartialEq)]
pub struct BalanceLayout {
    /// phase names (`water`, or `fluid` and `solid`)
    pub phases: Vec<String>,
    /// boundary tags, in the order of every inflow array
    pub boundary_tags: Vec<String>,
}

/// The mass balance of one phase at one output time (see [`BalanceLayout`]).
#[derive(Debug, Clone, PartialEq)]
pub struct PhaseBalance {
    /// volume in the domain (m³)
    pub volume: f64,
    /// cumulative volume through each boundary tag, positive into the domain (m³)
    pub boundary_inflow: Vec<f64>,
    /// cumulative clipping volume (m³)
    pub clipped_volume: f64,
    /// relative balance error (1)
    pub balance_error: f64,
}

impl std::fmt::Debug for UgridNetcdf {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("UgridNetcdf")
            .field("path", &self.path)
            .field("n_records", &self.n_records)
            .field("open", &self.file.is_some())
            .finish()
    }
}

const FACE_DIMS: &[&str] = &["mesh2d_nFaces"];
const FACE_TIME_DIMS: &[&str] = &["time", "mesh2d_nFaces"];

impl UgridNetcdf {
    /// Create `<dir>/<name>.nc` (removing an older one), define everything and write the mesh
    /// and the bed.
    pub fn new(ctx: &OutputContext) -> Result<Self, OutputError> {
        Self::create(ctx, None)
    }

    /// As [`UgridNetcdf::new`], with the mass-balance time series of `balance` when given.
    pub fn create(
        ctx: &OutputContext,
        balance: Option<&BalanceLayout>,
    ) -> Result<Self, OutputError> {
        let path = ctx.dir.join(format!("{}.nc", ctx.name));
        check_context(ctx, &path, RESERVED)?;
        check_balance(balance, ctx, &path)?;
        ensure_dir(ctx.dir)?;
        match fs::remove_file(&path) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(OutputError::io(&path, "remove the older file", e)),
        }
        let file = define_file(ctx, balance, &path)?;
        Ok(Self {
            path,
            file: Some(file),
            fields: ctx.fields.to_vec(),
            n_cells: ctx.mesh.n_cells(),
            n_records: 0,
            last_time: None,
            balance: balance.cloned(),
        })
    }

    /// Continue an existing `<dir>/<name>.nc` after its first `n_records` records (a resumed
    /// run): the file is rewritten atomically (`.tmp` + rename) with the mesh, the bed and
    /// exactly those records, every later record is dropped, and new records are appended.
    /// An error names the file when it has fewer records than asked for, or another mesh or
    /// field layout.
    pub fn resume(
        ctx: &OutputContext,
        balance: Option<&BalanceLayout>,
        n_records: usize,
    ) -> Result<Self, OutputError> {
        let path = ctx.dir.join(format!("{}.nc", ctx.name));
        check_context(ctx, &path, RESERVED)?;
        check_balance(balance, ctx, &path)?;
        let p = path.as_path();
        let old = nc(netcdf::open(p), p, "opening the file to resume")?;
        let dim = |name: &str| old.dimension(name).map(|d| d.len());
        let have = dim("time").unwrap_or(0);
        if have < n_records {
            return Err(OutputError::invalid(
                p,
                format!("holds {have} records; the checkpoint expects at least {n_records}"),
            ));
        }
        if dim("mesh2d_nFaces") != Some(ctx.mesh.n_cells()) {
            return Err(OutputError::invalid(
                p,
                format!(
                    "was written for {:?} faces; the mesh has {}",
                    dim("mesh2d_nFaces"),
                    ctx.mesh.n_cells()
                ),
            ));
        }
        let get =
            |name: &str, ext: &dyn Fn() -> netcdf::Extents| -> Result<Vec<f64>, OutputError> {
                let v = old.variable(name).ok_or_else(|| {
                    OutputError::invalid(p, format!("has no variable `{name}` to resume from"))
                })?;
                nc(v.get_values::<f64, _>(ext()), p, &format!("reading {name}"))
            };
        let tmp = super::tmp_path(&path);
        let result = (|| {
            let _ = fs::remove_file(&tmp);
            let file = define_file(ctx, balance, &tmp)?;
            let mut w = Self {
                path: tmp.clone(),
                file: Some(file),
                fields: ctx.fields.to_vec(),
                n_cells: ctx.mesh.n_cells(),
                n_records: 0,
                last_time: None,
                balance: balance.cloned(),
            };
            let n = ctx.mesh.n_cells();
            let nt = balance.map_or(0, |b| b.boundary_tags.len());
            for r in 0..n_records {
                let time = get("time", &|| (r..r + 1).into())?[0];
                let mut vals = Vec::with_capacity(ctx.fields.len());
                for f in ctx.fields {
                    vals.push(get(f.name, &|| {
                        [netcdf::Extent::from(r..r + 1), netcdf::Extent::from(0..n)].into()
                    })?);
                }
                let bal = match balance {
                    None => None,
                    Some(b) => {
                        let mut out = Vec::new();
                        for ph in &b.phases {
                            out.push(PhaseBalance {
                                volume: get(&format!("volume_{ph}"), &|| (r..r + 1).into())?[0],
                                boundary_inflow: if nt > 0 {
                                    get(&format!("boundary_inflow_{ph}"), &|| {
                                        [
                                            netcdf::Extent::from(r..r + 1),
                                            netcdf::Extent::from(0..nt),
                                        ]
                                        .into()
                                    })?
                                } else {
                                    Vec::new()
                                },
                                clipped_volume: get(&format!("clipped_volume_{ph}"), &|| {
                                    (r..r + 1).into()
                                })?[0],
                                balance_error: get(&format!("balance_error_{ph}"), &|| {
                                    (r..r + 1).into()
                                })?[0],
                            });
                        }
                        Some(out)
                    }
                };
                let refs: Vec<&[f64]> = vals.iter().map(|v| v.as_slice()).collect();
                w.write_record(
                    &Snapshot {
                        time,
                        step: 0,
                        values: &refs,
                    },
                    bal.as_deref(),
                )?;
            }
            if let Some(f) = w.file.take() {
                nc(f.close(), &tmp, "closing")?;
            }
            Ok(w)
        })();
        drop(old);
        let mut w = match result {
            Ok(w) => w,
            Err(e) => {
                let _ = fs::remove_file(&tmp);
                return Err(e);
            }
        };
        super::commit_tmp(&tmp, &path)?;
        w.file = Some(nc(netcdf::append(p), p, "reopening the file to append")?);
        w.path = path;
        Ok(w)
    }

    /// Write one record with the mass balance of every phase of the layout given at creation
    /// (`balance` must be given exactly when the file has a layout).
    pub fn snapshot_with_balance(
        &mut self,
        snap: &Snapshot,
        balance: Option<&[PhaseBalance]>,
    ) -> Result<(), OutputError> {
        self.write_record(snap, balance)
    }

    fn write_record(
        &mut self,
        snap: &Snapshot,
        balance: Option<&[PhaseBalance]>,
    ) -> Result<(), OutputError> {
        check_values(snap.values, &self.fields, self.n_cells, &self.path)?;
        check_time(snap.time, &self.path)?;
        if let Some(previous) = self.last_time {
            if snap.time <= previous {
                return Err(OutputError::TimeNotIncreasing {
                    target: self.path.display().to_string(),
                    time: snap.time,
                    previous,
                });
            }
        }
        match (&self.balance, balance) {
            (None, None) => {}
            (Some(l), Some(b))
                if b.len() == l.phases.len()
                    && b.iter()
                        .all(|p| p.boundary_inflow.len() == l.boundary_tags.len()) => {}
            _ => {
                return Err(OutputError::invalid(
                    &self.path,
                    "the mass balance given does not match the layout the file was created with",
                ))
            }
        }
        let rec = self.n_records;
        let path = self.path.clone();
        let p = path.as_path();
        let fields = self.fields.clone();
        let layout = self.balance.clone();
        let file = self.open_file()?;
        for (f, v) in fields.iter().zip(snap.values) {
            let mut var = file
                .variable_mut(f.name)
                .ok_or_else(|| OutputError::invalid(p, format!("variable {} vanished", f.name)))?;
            nc(
                var.put_values(v, (rec, ..)),
                p,
                &format!("writing {} record {rec}", f.name),
            )?;
        }
        if let (Some(l), Some(b)) = (&layout, balance) {
            for (ph, pb) in l.phases.iter().zip(b) {
                for (name, x) in [
                    (format!("volume_{ph}"), pb.volume),
                    (format!("clipped_volume_{ph}"), pb.clipped_volume),
                    (format!("balance_error_{ph}"), pb.balance_error),
                ] {
                    let mut var = file.variable_mut(&name).ok_or_else(|| {
                        OutputError::invalid(p, format!("variable {name} vanished"))
                    })?;
                    nc(
                        var.put_value(x, [rec]),
                        p,
                        &format!("writing {name} record {rec}"),
                    )?;
                }
                if !l.boundary_tags.is_empty() {
                    let name = format!("boundary_inflow_{ph}");
                    let mut var = file.variable_mut(&name).ok_or_else(|| {
                        OutputError::invalid(p, format!("variable {name} vanished"))
                    })?;
                    nc(
                        var.put_values(&pb.boundary_inflow, (rec, ..)),
                        p,
                        &format!("writing {name} record {rec}"),
                    )?;
                }
            }
        }
        let mut tv = file
            .variable_mut("time")
            .ok_or_else(|| OutputError::invalid(p, "variable time vanished"))?;
        nc(
            tv.put_value(snap.time, [rec]),
            p,
            &format!("writing time record {rec}"),
        )?;
        nc(file.sync(), p, "syncing")?;
        self.n_records += 1;
        self.last_time = Some(snap.time);
        Ok(())
    }
}

/// Check a balance layout: phase names usable in variable names, one inflow per boundary tag.
fn check_balance(
    balance: Option<&BalanceLayout>,
    ctx: &OutputContext,
    path: &Path,
) -> Result<(), OutputError> {
    let Some(b) = balance else { return Ok(()) };
    if b.phases.is_empty() {
        return Err(OutputError::invalid(
            path,
            "a mass-balance layout needs at least one phase",
        ));
    }
    for ph in &b.phases {
        let ok = ph.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
            && ph.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !ok {
            return Err(OutputError::invalid(
                path,
                format!("phase name `{ph}` must start with a letter and contain only ASCII letters, digits and `_`"),
            ));
        }
        let taken =
            |n: String| ctx.fields.iter().any(|f| f.name == n) || RESERVED.contains(&n.as_str());
        if taken(format!("volume_{ph}")) || taken(format!("boundary_inflow_{ph}")) {
            return Err(OutputError::invalid(
                path,
                format!("the mass-balance variables of phase `{ph}` clash with a field name"),
            ));
        }
    }
    Ok(())
}

/// Create a UGRID file at `p`, define everything (fields, maps, optional balance) and write
/// the mesh and the bed.
fn define_file(
    ctx: &OutputContext,
    balance: Option<&BalanceLayout>,
    p: &Path,
) -> Result<FileMut, OutputError> {
    {
        let mesh = ctx.mesh;
        let mut file = nc(
            netcdf::create_with(p, Options::_64BIT_OFFSET),
            p,
            "creating the file",
        )?;
        global_attrs(&mut file, "CF-1.8 UGRID-1.0", ctx.name, p)?;

        for (d, n) in [
            ("mesh2d_nNodes", mesh.n_nodes()),
            ("mesh2d_nEdges", mesh.n_edges()),
            ("mesh2d_nFaces", mesh.n_cells()),
            ("mesh2d_nMax_face_nodes", 3),
            ("Two", 2),
        ] {
            nc(
                file.add_dimension(d, n),
                p,
                &format!("defining dimension {d}"),
            )?;
        }
        nc(
            file.add_unlimited_dimension("time"),
            p,
            "defining dimension time",
        )?;
        let has_crs = define_crs(&mut file, ctx.crs, p)?;

        {
            let mut v = nc(
                file.add_variable::<i32>("mesh2d", &[]),
                p,
                "defining mesh2d",
            )?;
            put_attrs(
                &mut v,
                vec![
                    ("cf_role", "mesh_topology".into()),
                    ("long_name", "topology of the 2D triangle mesh".into()),
                    ("topology_dimension", 2i32.into()),
                    ("node_coordinates", "mesh2d_node_x mesh2d_node_y".into()),
                    ("face_node_connectivity", "mesh2d_face_nodes".into()),
                    ("face_dimension", "mesh2d_nFaces".into()),
                    ("edge_node_connectivity", "mesh2d_edge_nodes".into()),
                    ("edge_dimension", "mesh2d_nEdges".into()),
                    ("face_coordinates", "mesh2d_face_x mesh2d_face_y".into()),
                    ("source_mesh", mesh.source_name.as_str().into()),
                ],
                p,
            )?;
        }
        for (name, dim, loc, axis) in [
            ("mesh2d_node_x", "mesh2d_nNodes", "node", 'x'),
            ("mesh2d_node_y", "mesh2d_nNodes", "node", 'y'),
            ("mesh2d_face_x", "mesh2d_nFaces", "face", 'x'),
            ("mesh2d_face_y", "mesh2d_nFaces", "face", 'y'),
        ] {
            let mut v = nc(
                file.add_variable::<f64>(name, &[dim]),
                p,
                &format!("defining {name}"),
            )?;
            let what = if loc == "node" {
                "node"
            } else {
                "face centroid"
            };
            let mut a = meta_attrs(
                &format!("{axis} coordinate of the mesh {what}s"),
                "m",
                Some(if axis == 'x' {
                    "projection_x_coordinate"
                } else {
                    "projection_y_coordinate"
                }),
                false,
            );
            a.push(("mesh", "mesh2d".into()));
            a.push(("location", loc.into()));
            put_attrs(&mut v, a, p)?;
        }
        for (name, dims, role, long) in [
            (
                "mesh2d_face_nodes",
                ["mesh2d_nFaces", "mesh2d_nMax_face_nodes"],
                "face_node_connectivity",
                "nodes of each face, anticlockwise",
            ),
            (
                "mesh2d_edge_nodes",
                ["mesh2d_nEdges", "Two"],
                "edge_node_connectivity",
                "nodes of each edge",
            ),
        ] {
            let mut v = nc(
                file.add_variable::<i32>(name, &dims),
                p,
                &format!("defining {name}"),
            )?;
            put_attrs(
                &mut v,
                vec![
                    ("cf_role", role.into()),
                    ("long_name", long.into()),
                    ("start_index", 0i32.into()),
                ],
                p,
            )?;
        }
        define_time(&mut file, p)?;

        let face_attrs = |a: Vec<(&'static str, AttributeValue)>| {
            let mut a = a;
            a.push(("mesh", "mesh2d".into()));
            a.push(("location", "face".into()));
            a.push(("coordinates", "mesh2d_face_x mesh2d_face_y".into()));
            a
        };
        {
            let mut v = nc(
                file.add_variable::<f64>("mesh2d_face_area", FACE_DIMS),
                p,
                "defining mesh2d_face_area",
            )?;
            put_attrs(
                &mut v,
                face_attrs(meta_attrs(
                    "area of the mesh faces",
                    "m2",
                    Some("cell_area"),
                    false,
                )),
                p,
            )?;
        }
        {
            let mut v = nc(
                file.add_variable::<f64>("bed", FACE_DIMS),
                p,
                "defining bed",
            )?;
            put_attrs(
                &mut v,
                face_attrs(meta_attrs(
                    "bed elevation (topography under the flow)",
                    "m",
                    None,
                    has_crs,
                )),
                p,
            )?;
        }
        for f in ctx.fields {
            let mut v = nc(
                file.add_variable::<f64>(f.name, FACE_TIME_DIMS),
                p,
                &format!("defining {}", f.name),
            )?;
            put_attrs(
                &mut v,
                face_attrs(meta_attrs(f.long_name, f.units, f.standard_name, has_crs)),
                p,
            )?;
        }
        for (name, long, units) in [
            ("max_depth", "maximum flow depth over the run", "m"),
            (
                "max_speed",
                "maximum flow speed over the run (wet cells)",
                "m s-1",
            ),
            (
                "arrival_time",
                "first model time at which the flow depth exceeded depth_threshold (m)",
                "s",
            ),
        ] {
            let mut v = nc(
                file.add_variable::<f64>(name, FACE_DIMS),
                p,
                &format!("defining {name}"),
            )?;
            let mut a = face_attrs(meta_attrs(long, units, None, has_crs));
            a.push(("_FillValue", MAP_FILL_VALUE.into()));
            if name != "arrival_time" {
                a.push(("cell_methods", "time: maximum".into()));
            }
            if name != "max_depth" {
                // rewritten in place (same size) at finish
                a.push(("depth_threshold", f64::NAN.into()));
            }
            put_attrs(&mut v, a, p)?;
        }
        if let Some(b) = balance {
            define_balance(&mut file, b, p)?;
        }
        nc(file.enddef(), p, "leaving define mode")?;
        if let Some(b) = balance {
            if !b.boundary_tags.is_empty() {
                let strlen = b
                    .boundary_tags
                    .iter()
                    .map(|t| t.len())
                    .max()
                    .unwrap_or(1)
                    .max(1);
                let mut names = vec![0u8; b.boundary_tags.len() * strlen];
                for (k, t) in b.boundary_tags.iter().enumerate() {
                    names[k * strlen..k * strlen + t.len()].copy_from_slice(t.as_bytes());
                }
                let mut v = file
                    .variable_mut("boundary_name")
                    .ok_or_else(|| OutputError::invalid(p, "variable boundary_name vanished"))?;
                let chars: Vec<super::gauges::NcChar> =
                    names.into_iter().map(super::gauges::NcChar).collect();
                nc(v.put_values(&chars, ..), p, "writing boundary_name")?;
            }
        }

        // static data
        let nodes_x: Vec<f64> = mesh.nodes.iter().map(|&q| mesh.to_world(q)[0]).collect();
        let nodes_y: Vec<f64> = mesh.nodes.iter().map(|&q| mesh.to_world(q)[1]).collect();
        let face_x: Vec<f64> = (0..mesh.n_cells())
            .map(|c| mesh.centroid_world(c)[0])
            .collect();
        let face_y: Vec<f64> = (0..mesh.n_cells())
            .map(|c| mesh.centroid_world(c)[1])
            .collect();
        let face_nodes: Vec<i32> = mesh
            .triangles
            .iter()
            .flat_map(|t| t.iter().map(|&n| n as i32))
            .collect();
        let edge_nodes: Vec<i32> = mesh
            .edge_nodes
            .iter()
            .flat_map(|e| e.iter().map(|&n| n as i32))
            .collect();
        let mut put_f64 = |name: &str, data: &[f64]| -> Result<(), OutputError> {
            let mut v = file
                .variable_mut(name)
                .ok_or_else(|| OutputError::invalid(p, format!("variable {name} vanished")))?;
            nc(v.put_values(data, ..), p, &format!("writing {name}"))
        };
        put_f64("mesh2d_node_x", &nodes_x)?;
        put_f64("mesh2d_node_y", &nodes_y)?;
        put_f64("mesh2d_face_x", &face_x)?;
        put_f64("mesh2d_face_y", &face_y)?;
        put_f64("mesh2d_face_area", &mesh.cell_area)?;
        put_f64("bed", ctx.bed)?;
        for (name, data) in [
            ("mesh2d_face_nodes", &face_nodes),
            ("mesh2d_edge_nodes", &edge_nodes),
        ] {
            let mut v = file
                .variable_mut(name)
                .ok_or_else(|| OutputError::invalid(p, format!("variable {name} vanished")))?;
            nc(v.put_values(data, ..), p, &format!("writing {name}"))?;
        }
        for name in ["mesh2d", "crs"] {
            if let Some(mut v) = file.variable_mut(name) {
                nc(v.put_value(0i32, ()), p, &format!("writing {name}"))?;
            }
        }
        nc(file.sync(), p, "syncing")?;
        Ok(file)
    }
}

impl UgridNetcdf {
    /// Path of the file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Number of records written.
    pub fn n_records(&self) -> usize {
        self.n_records
    }

    fn open_file(&mut self) -> Result<&mut FileMut, OutputError> {
        let p = &self.path;
        self.file
            .as_mut()
            .ok_or_else(|| OutputError::invalid(p, "the file was already finished and closed"))
    }
}

impl Observer for UgridNetcdf {
    /// Write one record. A file created with a mass-balance layout needs
    /// [`UgridNetcdf::snapshot_with_balance`] instead.
    fn snapshot(&mut self, snap: &Snapshot) -> Result<(), OutputError> {
        self.write_record(snap, None)
    }

    fn finish(&mut self, maps: &MaxMaps) -> Result<(), OutputError> {
        let path = self.path.clone();
        let p = path.as_path();
        let n = self.n_cells;
        let file = self.open_file()?;
        for (name, v) in [
            ("max_depth", &maps.max_depth),
            ("max_speed", &maps.max_speed),
            ("arrival_time", &maps.arrival_time),
        ] {
            if v.len() != n {
                return Err(OutputError::Shape {
                    target: p.display().to_string(),
                    what: name.into(),
                    expected: n,
                    got: v.len(),
                });
            }
            let data: Vec<f64> = v
                .iter()
                .map(|&x| if x.is_finite() { x } else { MAP_FILL_VALUE })
                .collect();
            let mut var = file
                .variable_mut(name)
                .ok_or_else(|| OutputError::invalid(p, format!("variable {name} vanished")))?;
            nc(var.put_values(&data, ..), p, &format!("writing {name}"))?;
            if name != "max_depth" {
                nc(
                    var.put_attribute("depth_threshold", maps.arrival_threshold),
                    p,
                    &format!("setting {name}:depth_threshold"),
                )?;
            }
        }
        nc(file.sync(), p, "syncing")?;
        if let Some(f) = self.file.take() {
            nc(f.close(), p, "closing")?;
        }
        Ok(())
    }
}

/// Define the mass-balance dimensions and variables of `b` (in define mode).
fn define_balance(file: &mut FileMut, b: &BalanceLayout, p: &Path) -> Result<(), OutputError> {
    let nt = b.boundary_tags.len();
    if nt > 0 {
        let strlen = b
            .boundary_tags
            .iter()
            .map(|t| t.len())
            .max()
            .unwrap_or(1)
            .max(1);
        nc(
            file.add_dimension("boundary", nt),
            p,
            "defining dimension boundary",
        )?;
        nc(
            file.add_dimension("boundary_strlen", strlen),
            p,
            "defining dimension boundary_strlen",
        )?;
        let mut v = nc(
            file.add_variable::<super::gauges::NcChar>(
                "boundary_name",
                &["boundary", "boundary_strlen"],
            ),
            p,
            "defining boundary_name",
        )?;
        put_attrs(
            &mut v,
            vec![(
                "long_name",
                "boundary tag (physical group of the mesh lines)".into(),
            )],
            p,
        )?;
    }
    for ph in &b.phases {
        for (name, long, units) in [
            (format!("volume_{ph}"), format!("volume of the {ph} phase in the domain"), "m3"),
            (
                format!("clipped_volume_{ph}"),
                format!("cumulative {ph} volume added by clipping round-off negative thicknesses"),
                "m3",
            ),
            (
                format!("balance_error_{ph}"),
                format!("relative {ph} volume balance error: (volume - initial - inflow - clipped) / max(initial, volume, sum |inflow|)"),
                "1",
            ),
        ] {
            let mut v = nc(file.add_variable::<f64>(&name, &["time"]), p, &format!("defining {name}"))?;
            put_attrs(&mut v, vec![("long_name", long.into()), ("units", units.into())], p)?;
        }
        if nt > 0 {
            let name = format!("boundary_inflow_{ph}");
            let mut v = nc(
                file.add_variable::<f64>(&name, &["time", "boundary"]),
                p,
                &format!("defining {name}"),
            )?;
            put_attrs(
                &mut v,
                vec![
                    (
                        "long_name",
                        format!("cumulative {ph} volume that entered through each boundary tag since t = 0 (negative: left)").into(),
                    ),
                    ("units", "m3".into()),
                    ("coordinates", "boundary_name".into()),
                ],
                p,
            )?;
        }
    }
    Ok(())
}
