//! Gauges: time series of the cell values at named points.
//!
//! Each [`Gauge`] is located once in the mesh (the containing cell; a gauge outside the mesh
//! is an error naming it). [`GaugeRecorder::record`] stores the values of the containing cells
//! — call it every time step or at an interval, the caller decides. Records are kept in memory
//! (8 bytes × records × gauges × (fields + 1)) and written to two files by
//! [`GaugeRecorder::flush`]:
//!
//! * `<dir>/gauges.csv` — one row per record and gauge: `time [s],gauge,x [m],y [m],cell,`
//!   then one `name [units]` column per field (the header carries the units);
//! * `<dir>/<name>_gauges.nc` — CF-1.8 `featureType = "timeSeries"` (orthogonal
//!   multidimensional representation): dimensions `station`, `time`, `name_strlen`;
//!   `station_name(station, name_strlen)` (char, `cf_role = "timeseries_id"`), `x`, `y`,
//!   `bed`, `cell` per station, `time(time)` (unlimited: the classic format wants it first),
//!   and one `(time, station)` variable per field.
//!
//! Flush policy: both files are written atomically (`.tmp` + rename) by `flush`, which runs
//! at creation (empty files: an unwritable folder is reported before the run starts), at
//! [`Observer::finish`], and every `n` records when [`GaugeRecorder::set_flush_every`] was
//! given `Some(n)` (each flush rewrites the whole files: choose `n` so that this stays cheap).
//!
//! As an [`Observer`], a recorder records every snapshot (a snapshot at the time of the last
//! record is skipped, so `record` every step and `snapshot` together do not duplicate rows).

use std::io::Write;
use std::path::{Path, PathBuf};

use netcdf::types::{NcTypeDescriptor, NcVariableType};
use netcdf::{AttributeValue, Options};

use super::ugrid::{define_crs, define_time, global_attrs, meta_attrs, nc, put_attrs};
use super::{
    check_context, check_time, check_values, commit_tmp, ensure_dir, tmp_path, write_atomic,
    FieldMeta, MaxMaps, Observer, OutputContext, OutputError, Snapshot,
};
use crate::mesh::CellLocator;
use crate::raster::Crs;

/// A named observation point in world coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct Gauge {
    /// Name (unique within a run; printable ASCII is safest for every tool).
    pub name: String,
    /// World x (m).
    pub x: f64,
    /// World y (m).
    pub y: f64,
}

/// A NetCDF `char` (the netcdf crate reads/writes NC_CHAR only through such a type).
#[repr(transparent)]
#[derive(Clone, Copy)]
pub(crate) struct NcChar(pub(crate) u8);
// SAFETY: `NcChar` is a transparent one-byte type, matching the one-byte NC_CHAR element.
unsafe impl NcTypeDescriptor for NcChar {
    fn type_descriptor() -> NcVariableType {
        NcVariableType::Char
    }
}

/// Records the values of the cells containing the gauges.
#[derive(Debug)]
pub struct GaugeRecorder {
    dir: PathBuf,
    run_name: String,
    crs: Crs,
    gauges: Vec<Gauge>,
    cells: Vec<usize>,
    bed: Vec<f64>,
    fields: Vec<FieldMeta>,
    n_cells: usize,
    times: Vec<f64>,
    /// `values[(record * n_gauges + gauge) * n_fields + field]`
    values: Vec<f64>,
    flush_every: Option<usize>,
    since_flush: usize,
}

impl GaugeRecorder {
    /// Locate every gauge and write the (empty) output files.
    pub fn new(
        ctx: &OutputContext,
        gauges: Vec<Gauge>,
        locator: &CellLocator,
    ) -> Result<Self, OutputError> {
        let rec = Self::build(ctx, gauges, locator)?;
        rec.flush()?;
        Ok(rec)
    }

    /// Continue the gauge files of a stopped run after their first `n_records` records (a
    /// resumed run): the records are read back from `<name>_gauges.nc` (bit for bit), later
    /// ones are dropped and both files are rewritten atomically. An error names the file when
    /// it holds fewer records or other gauges.
    pub fn resume(
        ctx: &OutputContext,
        gauges: Vec<Gauge>,
        locator: &CellLocator,
        n_records: usize,
    ) -> Result<Self, OutputError> {
        let mut rec = Self::build(ctx, gauges, locator)?;
        let path = rec.netcdf_path();
        let p = path.as_path();
        let file = nc(netcdf::open(p), p, "opening the file to resume")?;
        let ng = rec.gauges.len();
        let have = file.dimension("time").map_or(0, |d| d.len());
        let stations = file.dimension("station").map_or(0, |d| d.len());
        if have < n_records || stations != ng {
            return Err(OutputError::invalid(
                p,
                format!(
                    "holds {have} records of {stations} gauges; the checkpoint expects at least {n_records} records of {ng} gauges"
                ),
            ));
        }
        if n_records > 0 {
            let get = |name: &str, ext: netcdf::Extents| -> Result<Vec<f64>, OutputError> {
                let v = file.variable(name).ok_or_else(|| {
                    OutputError::invalid(p, format!("has no variable `{name}` to resume from"))
                })?;
                nc(v.get_values::<f64, _>(ext), p, &format!("reading {name}"))
            };
            rec.times = get("time", [netcdf::Extent::from(0..n_records)].into())?;
            let nf = rec.fields.len();
            rec.values = vec![0.0; n_records * ng * nf];
            for (k, f) in rec.fields.clone().iter().enumerate() {
                let series = get(
                    f.name,
                    [
                        netcdf::Extent::from(0..n_records),
                        netcdf::Extent::from(0..ng),
                    ]
                    .into(),
                )?;
                for (i, v) in series.into_iter().enumerate() {
                    rec.values[i * nf + k] = v;
                }
            }
        }
        drop(file);
        rec.flush()?;
        Ok(rec)
    }

    fn build(
        ctx: &OutputContext,
        gauges: Vec<Gauge>,
        locator: &CellLocator,
    ) -> Result<Self, OutputError> {
        let csv = ctx.dir.join("gauges.csv");
        check_context(
            ctx,
            &csv,
            &["time", "gauge", "x", "y", "cell", "bed", "station_name"],
        )?;
        let mesh = ctx.mesh;
        let mut cells = Vec::with_capacity(gauges.len());
        for (i, g) in gauges.iter().enumerate() {
            if g.name.is_empty() || g.name.contains(['\n', '\r', '\0']) {
                return Err(OutputError::invalid(
                    &csv,
                    format!(
                        "gauge {i} has the name {:?}; expected a non-empty single-line name",
                        g.name
                    ),
                ));
            }
            if gauges[..i].iter().any(|h| h.name == g.name) {
                return Err(OutputError::invalid(
                    &csv,
                    format!(
                        "gauge name `{}` appears twice; gauge names must be unique",
                        g.name
                    ),
                ));
            }
            match locator.locate(mesh, g.x, g.y) {
                Some(c) => cells.push(c),
                None => {
                    let b = mesh.bbox_world();
                    return Err(OutputError::GaugeOutsideMesh {
                        name: g.name.clone(),
                        x: g.x,
                        y: g.y,
                        mesh: mesh.source_name.clone(),
                        x0: b[0],
                        x1: b[2],
                        y0: b[1],
                        y1: b[3],
                    });
                }
            }
        }
        ensure_dir(ctx.dir)?;
        let rec = Self {
            dir: ctx.dir.to_path_buf(),
            run_name: ctx.name.to_string(),
            crs: ctx.crs.clone(),
            bed: cells.iter().map(|&c| ctx.bed[c]).collect(),
            cells,
            gauges,
            fields: ctx.fields.to_vec(),
            n_cells: mesh.n_cells(),
            times: Vec::new(),
            values: Vec::new(),
            flush_every: None,
            since_flush: 0,
        };
        Ok(rec)
    }

    /// Also flush every `n` records (`None`: only at creation and finish).
    pub fn set_flush_every(&mut self, n: Option<usize>) {
        self.flush_every = n.filter(|&n| n > 0);
    }

    /// The gauges, in order.
    pub fn gauges(&self) -> &[Gauge] {
        &self.gauges
    }

    /// The cell containing each gauge.
    pub fn cells(&self) -> &[usize] {
        &self.cells
    }

    /// Number of records stored.
    pub fn n_records(&self) -> usize {
        self.times.len()
    }

    /// Stored value of `field` at `gauge` in record `record`.
    pub fn value(&self, record: usize, gauge: usize, field: usize) -> f64 {
        self.values[(record * self.gauges.len() + gauge) * self.fields.len() + field]
    }

    /// Path of the CSV file.
    pub fn csv_path(&self) -> PathBuf {
        self.dir.join("gauges.csv")
    }

    /// Path of the NetCDF file.
    pub fn netcdf_path(&self) -> PathBuf {
        self.dir.join(format!("{}_gauges.nc", self.run_name))
    }

    /// Store the values (one `n_cells` slice per field, in the order of the fields) of the
    /// gauge cells at `time`. A time equal to the last recorded one is ignored; an earlier
    /// one is an error.
    pub fn record(&mut self, time: f64, values: &[&[f64]]) -> Result<(), OutputError> {
        let csv = self.csv_path();
        check_values(values, &self.fields, self.n_cells, &csv)?;
        check_time(time, &csv)?;
        if let Some(&previous) = self.times.last() {
            if time == previous {
                return Ok(());
            }
            if time <= previous {
                return Err(OutputError::TimeNotIncreasing {
                    target: csv.display().to_string(),
                    time,
                    previous,
                });
            }
        }
        self.times.push(time);
        for &c in &self.cells {
            self.values.extend(values.iter().map(|v| v[c]));
        }
        self.since_flush += 1;
        if self.flush_every.is_some_and(|n| self.since_flush >= n) {
            self.flush()?;
        }
        Ok(())
    }

    /// Write `gauges.csv` and `<name>_gauges.nc` with everything recorded so far (atomically).
    pub fn flush(&self) -> Result<(), OutputError> {
        self.write_csv()?;
        self.write_netcdf()
    }

    fn write_csv(&self) -> Result<(), OutputError> {
        let path = self.csv_path();
        let quote = |s: &str| {
            if s.contains([',', '"']) {
                format!("\"{}\"", s.replace('"', "\"\""))
            } else {
                s.to_string()
            }
        };
        write_atomic(&path, |w| {
            let io = |e| OutputError::io(&path, "write", e);
            let mut line = String::from("time [s],gauge,x [m],y [m],cell");
            for f in &self.fields {
                line.push_str(&format!(",{}", quote(&format!("{} [{}]", f.name, f.units))));
            }
            line.push('\n');
            w.write_all(line.as_bytes()).map_err(io)?;
            let nf = self.fields.len();
            for (r, t) in self.times.iter().enumerate() {
                for (g, gauge) in self.gauges.iter().enumerate() {
                    line.clear();
                    line.push_str(&format!(
                        "{t},{},{},{},{}",
                        quote(&gauge.name),
                        gauge.x,
                        gauge.y,
                        self.cells[g]
                    ));
                    let base = (r * self.gauges.len() + g) * nf;
                    for v in &self.values[base..base + nf] {
                        line.push_str(&format!(",{v}"));
                    }
                    line.push('\n');
                    w.write_all(line.as_bytes()).map_err(io)?;
                }
            }
            Ok(())
        })
    }

    fn write_netcdf(&self) -> Result<(), OutputError> {
        let path = self.netcdf_path();
        let tmp = tmp_path(&path);
        let result = self.write_netcdf_to(&tmp, &path);
        match result {
            Ok(()) => commit_tmp(&tmp, &path),
            Err(e) => {
                let _ = std::fs::remove_file(&tmp);
                Err(e)
            }
        }
    }

    fn write_netcdf_to(&self, tmp: &Path, final_path: &Path) -> Result<(), OutputError> {
        let p = tmp;
        let ng = self.gauges.len();
        let nt = self.times.len();
        let nf = self.fields.len();
        let strlen = self
            .gauges
            .iter()
            .map(|g| g.name.len())
            .max()
            .unwrap_or(1)
            .max(1);
        let mut file = nc(
            netcdf::create_with(p, Options::_64BIT_OFFSET),
            p,
            "creating the file",
        )?;
        let title = format!(
            "{}: gauge time series",
            final_path
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("lahar")
        );
        global_attrs(&mut file, "CF-1.8", &title, p)?;
        nc(
            file.add_attribute("featureType", "timeSeries"),
            p,
            "setting featureType",
        )?;
        nc(
            file.add_dimension("station", ng),
            p,
            "defining dimension station",
        )?;
        nc(
            file.add_dimension("name_strlen", strlen),
            p,
            "defining dimension name_strlen",
        )?;
        nc(
            file.add_unlimited_dimension("time"),
            p,
            "defining dimension time",
        )?;
        let has_crs = define_crs(&mut file, &self.crs, p)?;
        {
            let mut v = nc(
                file.add_variable::<NcChar>("station_name", &["station", "name_strlen"]),
                p,
                "defining station_name",
            )?;
            put_attrs(
                &mut v,
                vec![
                    ("long_name", "gauge name".into()),
                    ("cf_role", "timeseries_id".into()),
                ],
                p,
            )?;
        }
        for (name, std_name, long) in [
            ("x", "projection_x_coordinate", "gauge x coordinate"),
            ("y", "projection_y_coordinate", "gauge y coordinate"),
        ] {
            let mut v = nc(
                file.add_variable::<f64>(name, &["station"]),
                p,
                &format!("defining {name}"),
            )?;
            let mut a = meta_attrs(long, "m", Some(std_name), false);
            a.push(("axis", name.to_uppercase().into()));
            put_attrs(&mut v, a, p)?;
        }
        {
            let mut v = nc(
                file.add_variable::<f64>("bed", &["station"]),
                p,
                "defining bed",
            )?;
            let mut a = meta_attrs("bed elevation of the gauge cell", "m", None, has_crs);
            a.push(("coordinates", "x y station_name".into()));
            put_attrs(&mut v, a, p)?;
            let mut v = nc(
                file.add_variable::<i32>("cell", &["station"]),
                p,
                "defining cell",
            )?;
            put_attrs(
                &mut v,
                vec![(
                    "long_name",
                    AttributeValue::from("mesh cell containing the gauge (0-based)"),
                )],
                p,
            )?;
        }
        define_time(&mut file, p)?;
        for f in &self.fields {
            let mut v = nc(
                file.add_variable::<f64>(f.name, &["time", "station"]),
                p,
                &format!("defining {}", f.name),
            )?;
            let mut a = meta_attrs(f.long_name, f.units, f.standard_name, has_crs);
            a.push(("coordinates", "time x y station_name".into()));
            put_attrs(&mut v, a, p)?;
        }
        nc(file.enddef(), p, "leaving define mode")?;

        let mut names = vec![NcChar(0); ng * strlen];
        for (g, gauge) in self.gauges.iter().enumerate() {
            for (k, b) in gauge.name.bytes().enumerate() {
                names[g * strlen + k] = NcChar(b);
            }
        }
        macro_rules! put {
            ($name:expr, $data:expr, $ext:expr) => {{
                let mut v = file.variable_mut($name).ok_or_else(|| {
                    OutputError::invalid(p, format!("variable {} vanished", $name))
                })?;
                nc(v.put_values($data, $ext), p, &format!("writing {}", $name))?;
            }};
        }
        if ng > 0 {
            put!("station_name", &names, ..);
            let xs: Vec<f64> = self.gauges.iter().map(|g| g.x).collect();
            let ys: Vec<f64> = self.gauges.iter().map(|g| g.y).collect();
            let cells: Vec<i32> = self.cells.iter().map(|&c| c as i32).collect();
            put!("x", &xs, ..);
            put!("y", &ys, ..);
            put!("bed", &self.bed, ..);
            put!("cell", &cells, ..);
        }
        if nt > 0 {
            put!("time", &self.times, ..);
            if ng > 0 {
                let mut series = vec![0.0; nt * ng];
                for (k, f) in self.fields.iter().enumerate() {
                    for (i, s) in series.iter_mut().enumerate() {
                        *s = self.values[i * nf + k];
                    }
                    put!(f.name, &series, (0..nt, 0..ng));
                }
            }
        }
        for name in ["crs"] {
            if file.variable(name).is_some() {
                put!(name, &[0i32], ());
            }
        }
        nc(file.sync(), p, "syncing")?;
        nc(file.close(), p, "closing")
    }
}

impl Observer for GaugeRecorder {
    fn snapshot(&mut self, snap: &Snapshot) -> Result<(), OutputError> {
        self.record(snap.time, snap.values)
    }
    fn finish(&mut self, _maps: &MaxMaps) -> Result<(), OutputError> {
        self.flush()
    }
}
