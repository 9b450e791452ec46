//! Outputs: VTK/PVD snapshots, UGRID NetCDF time series, gauges, maximum and arrival maps.
//!
//! The solver holds cell-centred values on a triangle [`Mesh`]; this module turns them into
//! files that geoscientists open in ParaView, QGIS, xarray or a spreadsheet. The physics never
//! sees any of it: the solver describes its fields once with static [`FieldMeta`]s and hands
//! every output time a [`Snapshot`] (one slice per field, in the same order) to each
//! [`Observer`].
//!
//! | writer | files | when |
//! |---|---|---|
//! | [`VtkSeries`] | `<name>_NNNN.vtu` (VTK XML UnstructuredGrid) + `<name>.pvd` collection, `<name>_max.vtu` | every snapshot; max maps at finish |
//! | [`UgridNetcdf`] | `<name>.nc` (UGRID-1.0 / CF-1.8) | one record appended and synced per snapshot; max maps at finish |
//! | [`GaugeRecorder`] | `gauges.csv`, `<name>_gauges.nc` (CF timeSeries) | [`GaugeRecorder::record`] as often as the caller likes; files at flush / finish |
//! | [`write_map_geotiffs`] | `<name>_max_depth.tif`, `_max_speed.tif`, `_arrival_time.tif` | once, at the end |
//!
//! [`MaxMaps`] accumulates the maximum depth, maximum speed and arrival time of every cell;
//! the solver updates it every time step and passes it to [`Observer::finish`].
//!
//! Every file except the growing `<name>.nc` is written to `<file>.tmp` in the same folder and
//! renamed over the target, so a reader (or a crash) never sees a half-written file. The
//! `.nc` is deliberately written in place: it is created fresh at run start and synced after
//! every record, so it is readable during the run and valid after a crash (classic 64-bit
//! offset format, whose header records the number of complete records).
//!
//! Typical use by the solver:
//! ```no_run
//! # use lahar::output::*;
//! # fn run(ctx: &OutputContext, h: &[f64], hu: &[f64], speed: &[f64]) -> Result<(), OutputError> {
//! let mut observers: Vec<Box<dyn Observer>> =
//!     vec![Box::new(VtkSeries::new(ctx)?), Box::new(UgridNetcdf::new(ctx)?)];
//! let mut maps = MaxMaps::new(ctx.mesh.n_cells(), 1e-3);
//! // ... every time step:
//! maps.update(0.5, h, speed);
//! // ... every output time:
//! let values: [&[f64]; 2] = [h, hu];
//! for o in observers.iter_mut() {
//!     o.snapshot(&Snapshot { time: 0.5, step: 10, values: &values })?;
//! }
//! // ... at the end:
//! for o in observers.iter_mut() {
//!     o.finish(&maps)?;
//! }
//! write_map_geotiffs(ctx, &maps, 5.0)?;
//! # Ok(()) }
//! ```

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use thiserror::Error;

use crate::mesh::Mesh;
use crate::raster::Crs;

mod gauges;
mod geotiff_write;
mod pvd;
mod ugrid;
mod vtk;

pub use gauges::{Gauge, GaugeRecorder};
pub use geotiff_write::{write_map_geotiffs, MapGrid, GEOTIFF_NODATA};
pub use pvd::write_pvd;
pub use ugrid::{BalanceLayout, PhaseBalance, UgridNetcdf};
pub use vtk::VtkSeries;

/// Units of every time coordinate written (NetCDF `time` variables).
///
/// The model clock starts at 0 s and has no calendar date; CF checkers require a time
/// coordinate to have units "`<unit> since <reference>`", so a nominal reference date is used
/// and each time variable says so in its `comment`.
pub const TIME_UNITS: &str = "seconds since 1970-01-01 00:00:00";
/// The `comment` attribute explaining [`TIME_UNITS`].
pub const TIME_COMMENT: &str =
    "model time since the start of the simulation; the reference date 1970-01-01 is nominal";
/// Fill value of the NetCDF max/arrival maps where a cell was never reached (also the
/// GeoTIFF NODATA value).
pub const MAP_FILL_VALUE: f64 = -9999.0;

/// Metadata of one cell field (static: no string-keyed state in the physics).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldMeta {
    /// Short variable name used in files (`h`, `hu`, ...): letters, digits and `_`.
    pub name: &'static str,
    /// Human-readable description (NetCDF `long_name`).
    pub long_name: &'static str,
    /// UDUNITS units string (`m`, `m2 s-1`, `1`).
    pub units: &'static str,
    /// CF standard name, where one exists.
    pub standard_name: Option<&'static str>,
}

/// Values of one snapshot: the time and one slice of `n_cells` values per field, in the same
/// order as the [`FieldMeta`]s given at creation ([`OutputContext::fields`]).
#[derive(Debug, Clone, Copy)]
pub struct Snapshot<'a> {
    /// Model time (s since the start of the run).
    pub time: f64,
    /// Time-step number.
    pub step: u64,
    /// One slice per field, each `n_cells` long.
    pub values: &'a [&'a [f64]],
}

/// Everything an output writer needs to know about the run, fixed for the whole run.
#[derive(Debug, Clone, Copy)]
pub struct OutputContext<'a> {
    /// The mesh (world coordinates = local + `mesh.origin`).
    pub mesh: &'a Mesh,
    /// CRS of the mesh coordinates.
    pub crs: &'a Crs,
    /// Bed elevation per cell (m).
    pub bed: &'a [f64],
    /// Run name: prefix of every file.
    pub name: &'a str,
    /// Output folder (created if missing).
    pub dir: &'a Path,
    /// The fields of every [`Snapshot`], in order.
    pub fields: &'a [FieldMeta],
}

/// A sink of snapshots (VTK series, NetCDF, gauges, ...).
pub trait Observer {
    /// Write (or store) one snapshot. Times must increase from one call to the next.
    fn snapshot(&mut self, snap: &Snapshot) -> Result<(), OutputError>;
    /// End of the run: write the maximum/arrival maps where the format has room for them and
    /// close the files.
    fn finish(&mut self, maps: &MaxMaps) -> Result<(), OutputError>;
}

/// Why an output could not be written. Every variant names the file (or gauge) concerned.
#[derive(Debug, Error)]
pub enum OutputError {
    /// Operating-system I/O failure.
    #[error("{path}: cannot {action}: {source}")]
    Io {
        /// file or folder
        path: String,
        /// what was being done ("create output directory", "write", ...)
        action: &'static str,
        /// the OS error
        source: std::io::Error,
    },
    /// NetCDF library failure.
    #[error("{path}: NetCDF error while {action}: {source}")]
    NetCdf {
        /// file
        path: String,
        /// what was being done
        action: String,
        /// library error
        source: netcdf::Error,
    },
    /// VTK (vtkio) failure.
    #[error("{path}: cannot write VTK file: {msg}")]
    Vtk {
        /// file
        path: String,
        /// library message
        msg: String,
    },
    /// TIFF encoder failure.
    #[error("{path}: cannot write GeoTIFF: {msg}")]
    Tiff {
        /// file
        path: String,
        /// library message
        msg: String,
    },
    /// A gauge is not inside any mesh cell.
    #[error("gauge `{name}` at ({x:.3}, {y:.3}) is outside the mesh {mesh} (node bounding box x ∈ [{x0:.3}, {x1:.3}], y ∈ [{y0:.3}, {y1:.3}]); expected a point inside a triangle")]
    GaugeOutsideMesh {
        /// gauge name
        name: String,
        /// world x
        x: f64,
        /// world y
        y: f64,
        /// mesh source name
        mesh: String,
        /// bbox
        x0: f64,
        /// bbox
        x1: f64,
        /// bbox
        y0: f64,
        /// bbox
        y1: f64,
    },
    /// A slice has the wrong length or the wrong number of fields was given.
    #[error("{target}: {what} has length {got}, expected {expected}")]
    Shape {
        /// file (or writer) concerned
        target: String,
        /// which array
        what: String,
        /// expected length
        expected: usize,
        /// actual length
        got: usize,
    },
    /// Snapshot or record times must increase.
    #[error("{target}: time {time} s is not after the previous one ({previous} s); output times must increase")]
    TimeNotIncreasing {
        /// file concerned
        target: String,
        /// offending time
        time: f64,
        /// previous time
        previous: f64,
    },
    /// A request that cannot be satisfied (bad name, bad resolution, writer already finished).
    #[error("{target}: {msg}")]
    Invalid {
        /// file or writer concerned
        target: String,
        /// what is wrong and what was expected
        msg: String,
    },
}

impl OutputError {
    pub(crate) fn io(path: &Path, action: &'static str, source: std::io::Error) -> Self {
        OutputError::Io {
            path: path.display().to_string(),
            action,
            source,
        }
    }
    pub(crate) fn netcdf(path: &Path, action: impl Into<String>, source: netcdf::Error) -> Self {
        OutputError::NetCdf {
            path: path.display().to_string(),
            action: action.into(),
            source,
        }
    }
    pub(crate) fn invalid(target: &Path, msg: impl Into<String>) -> Self {
        OutputError::Invalid {
            target: target.display().to_string(),
            msg: msg.into(),
        }
    }
}

/// Maximum depth, maximum speed and arrival time of every cell over a run.
///
/// `update` is called every time step and is a single pass over the cells. A cell counts as
/// reached (wet) when its depth exceeds `arrival_threshold`; `arrival_time` is the first time
/// it was reached (NaN until then) and `max_speed` only takes the speed of wet cells into
/// account, so the spurious speeds of nearly dry cells (u = hu/h with h → 0) do not pollute
/// the map. `max_depth` takes every finite depth.
#[derive(Debug, Clone, PartialEq)]
pub struct MaxMaps {
    /// Depth threshold (m) above which a cell is reached.
    pub arrival_threshold: f64,
    /// Largest depth seen per cell (m), 0 initially.
    pub max_depth: Vec<f64>,
    /// Largest speed seen per wet cell (m/s), 0 initially.
    pub max_speed: Vec<f64>,
    /// First time the depth exceeded the threshold (s); NaN while never reached.
    pub arrival_time: Vec<f64>,
}

impl MaxMaps {
    /// Empty maps for `n_cells` cells.
    pub fn new(n_cells: usize, arrival_threshold: f64) -> Self {
        Self {
            arrival_threshold,
            max_depth: vec![0.0; n_cells],
            max_speed: vec![0.0; n_cells],
            arrival_time: vec![f64::NAN; n_cells],
        }
    }

    /// Number of cells.
    pub fn n_cells(&self) -> usize {
        self.max_depth.len()
    }

    /// Account for the state at `time`: `depth` and `speed` per cell (`n_cells` long each;
    /// shorter slices update only their prefix, as the zip stops at the shortest).
    pub fn update(&mut self, time: f64, depth: &[f64], speed: &[f64]) {
        debug_assert_eq!(depth.len(), self.max_depth.len());
        debug_assert_eq!(speed.len(), self.max_depth.len());
        let thr = self.arrival_threshold;
        for ((((&h, &u), hmax), umax), arrival) in depth
            .iter()
            .zip(speed)
            .zip(self.max_depth.iter_mut())
            .zip(self.max_speed.iter_mut())
            .zip(self.arrival_time.iter_mut())
        {
            if h > *hmax {
                *hmax = h;
            }
            if h > thr {
                if u > *umax {
                    *umax = u;
                }
                if arrival.is_nan() {
                    *arrival = time;
                }
            }
        }
    }

    /// Number of cells that were reached.
    pub fn n_reached(&self) -> usize {
        self.arrival_time.iter().filter(|t| !t.is_nan()).count()
    }
}

/// `<path>.tmp`: the temporary name used while writing `path`.
pub(crate) fn tmp_path(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(".tmp");
    PathBuf::from(s)
}

/// Create the output folder if missing, with an error naming it.
pub(crate) fn ensure_dir(dir: &Path) -> Result<(), OutputError> {
    fs::create_dir_all(dir).map_err(|e| OutputError::io(dir, "create output directory", e))?;
    if !dir.is_dir() {
        return Err(OutputError::invalid(dir, "is not a directory"));
    }
    Ok(())
}

/// Rename a finished temporary file over its target.
pub(crate) fn commit_tmp(tmp: &Path, path: &Path) -> Result<(), OutputError> {
    fs::rename(tmp, path).map_err(|e| {
        let _ = fs::remove_file(tmp);
        OutputError::io(path, "rename the temporary file over", e)
    })
}

/// Write `path` atomically: `write` fills `<path>.tmp`, which is synced and renamed over
/// `path`. On any error the temporary file is removed.
pub(crate) fn write_atomic<F>(path: &Path, write: F) -> Result<(), OutputError>
where
    F: FnOnce(&mut BufWriter<File>) -> Result<(), OutputError>,
{
    let tmp = tmp_path(path);
    let result = (|| {
        let file = File::create(&tmp).map_err(|e| OutputError::io(&tmp, "create", e))?;
        let mut w = BufWriter::new(file);
        write(&mut w)?;
        w.flush().map_err(|e| OutputError::io(&tmp, "write", e))?;
        let file = w
            .into_inner()
            .map_err(|e| OutputError::io(&tmp, "write", e.into_error()))?;
        file.sync_all()
            .map_err(|e| OutputError::io(&tmp, "sync", e))?;
        drop(file);
        commit_tmp(&tmp, path)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// Write a text file atomically (temporary name, sync, rename).
pub(crate) fn write_text_atomic(path: &Path, text: &str) -> Result<(), OutputError> {
    write_atomic(path, |w| {
        w.write_all(text.as_bytes())
            .map_err(|e| OutputError::io(path, "write", e))
    })
}

/// Check a context: bed length, field names (valid, unique, not reserved).
pub(crate) fn check_context(
    ctx: &OutputContext,
    target: &Path,
    reserved: &[&str],
) -> Result<(), OutputError> {
    let n = ctx.mesh.n_cells();
    if ctx.bed.len() != n {
        return Err(OutputError::Shape {
            target: target.display().to_string(),
            what: "bed".into(),
            expected: n,
            got: ctx.bed.len(),
        });
    }
    if ctx.name.is_empty() || ctx.name.contains(['/', '\\']) {
        return Err(OutputError::invalid(
            target,
            format!(
                "run name `{}` must be non-empty and contain no path separator",
                ctx.name
            ),
        ));
    }
    for (i, f) in ctx.fields.iter().enumerate() {
        let ok = f
            .name
            .chars()
            .next()
            .is_some_and(|c| c.is_ascii_alphabetic())
            && f.name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !ok {
            return Err(OutputError::invalid(
                target,
                format!(
                    "field name `{}` must start with a letter and contain only ASCII letters, digits and `_`",
                    f.name
                ),
            ));
        }
        if reserved.contains(&f.name) {
            return Err(OutputError::invalid(
                target,
                format!("field name `{}` is reserved for a variable of the file itself; reserved: {reserved:?}", f.name),
            ));
        }
        if ctx.fields[..i].iter().any(|g| g.name == f.name) {
            return Err(OutputError::invalid(
                target,
                format!("field name `{}` appears twice", f.name),
            ));
        }
    }
    Ok(())
}

/// Check the shape of a snapshot's values against the fields and the cell count.
pub(crate) fn check_values(
    values: &[&[f64]],
    fields: &[FieldMeta],
    n_cells: usize,
    target: &Path,
) -> Result<(), OutputError> {
    if values.len() != fields.len() {
        return Err(OutputError::Shape {
            target: target.display().to_string(),
            what: "snapshot field list".into(),
            expected: fields.len(),
            got: values.len(),
        });
    }
    for (v, f) in values.iter().zip(fields) {
        if v.len() != n_cells {
            return Err(OutputError::Shape {
                target: target.display().to_string(),
                what: format!("field `{}`", f.name),
                expected: n_cells,
                got: v.len(),
            });
        }
    }
    Ok(())
}

/// A snapshot time must be finite.
pub(crate) fn check_time(time: f64, target: &Path) -> Result<(), OutputError> {
    if time.is_finite() {
        Ok(())
    } else {
        Err(OutputError::invalid(
            target,
            format!("output time {time}: expected a finite number of seconds"),
        ))
    }
}

/// Current UTC time as `YYYY-MM-DDThh:mm:ssZ` (for NetCDF `history`).
pub(crate) fn utc_now_iso() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let days = secs.div_euclid(86_400);
    let rem = secs.rem_euclid(86_400);
    // civil-from-days (H. Hinnant's algorithm)
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        (rem / 60) % 60,
        rem % 60
    )
}

/// `source` attribute of every NetCDF file.
pub(crate) fn source_attribute() -> String {
    format!(
        "lahar {} (finite-volume two-phase debris-flow solver)",
        env!("CARGO_PKG_VERSION")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn max_maps_track_maxima_and_first_arrival() {
        let mut m = MaxMaps::new(3, 0.01);
        m.update(1.0, &[0.0, 0.005, 0.5], &[9.0, 9.0, 2.0]);
        m.update(2.0, &[0.02, 0.001, 0.3], &[1.0, 7.0, 3.0]);
        m.update(3.0, &[0.01, 0.0, 0.7], &[5.0, 8.0, 1.0]);
        assert_eq!(m.max_depth, vec![0.02, 0.005, 0.7]);
        // speeds only count where the depth exceeds the threshold (0.01 is not > 0.01)
        assert_eq!(m.max_speed, vec![1.0, 0.0, 3.0]);
        assert_eq!(m.arrival_time[0], 2.0);
        assert!(m.arrival_time[1].is_nan());
        assert_eq!(m.arrival_time[2], 1.0);
        assert_eq!(m.n_reached(), 2);
    }

    #[test]
    fn iso_date_is_well_formed() {
        let s = utc_now_iso();
        assert_eq!(s.len(), 20, "{s}");
        assert!(s.starts_with("20") && s.ends_with('Z'), "{s}");
    }

    #[test]
    fn atomic_write_leaves_no_tmp_on_error() {
        let dir = std::env::temp_dir().join(format!("lahar_atomic_{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.txt");
        write_atomic(&p, |w| {
            w.write_all(b"ok")
                .map_err(|e| OutputError::io(&p, "write", e))
        })
        .unwrap();
        assert_eq!(fs::read_to_string(&p).unwrap(), "ok");
        let r = write_atomic(&p, |_| Err(OutputError::invalid(&p, "boom")));
        assert!(r.is_err());
        assert_eq!(fs::read_to_string(&p).unwrap(), "ok");
        assert!(!tmp_path(&p).exists());
        fs::remove_dir_all(&dir).unwrap();
    }
}
