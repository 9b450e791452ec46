//! DEM and initial-field rasters: reading (ESRI ASCII, GeoTIFF, NetCDF), bilinear sampling,
//! GeoTIFF writing, coordinate reference systems.
//!
//! Convention: cell-centred values, row 0 is the **northern** row, `data` is row-major.
//! A NODATA cell is stored as NaN.

use thiserror::Error;

/// Coordinate reference system as far as we know it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Crs {
    /// EPSG code, when one was found.
    pub epsg: Option<u32>,
    /// WKT text (e.g. from a `.prj` file), when there is one.
    pub wkt: Option<String>,
}

/// A georeferenced regular grid of f64 values.
#[derive(Debug, Clone)]
pub struct Raster {
    /// Where it came from (path), for messages.
    pub source_name: String,
    /// Number of columns (west → east).
    pub ncols: usize,
    /// Number of rows (north → south).
    pub nrows: usize,
    /// x of the western edge of column 0 (m, or degrees for geographic grids).
    pub x_west: f64,
    /// y of the northern edge of row 0.
    pub y_north: f64,
    /// Cell size in x (> 0).
    pub dx: f64,
    /// Cell size in y (> 0).
    pub dy: f64,
    /// Values, row-major, `data[row * ncols + col]`; NaN = NODATA.
    pub data: Vec<f64>,
    /// CRS.
    pub crs: Crs,
}

/// Errors from reading, sampling or writing rasters.
#[derive(Debug, Error)]
pub enum RasterError {
    /// I/O or format problem in a file.
    #[error("{path}: {msg}")]
    Format {
        /// file
        path: String,
        /// what was wrong / what was expected
        msg: String,
    },
    /// A sample point lies outside the raster.
    #[error("{path}: point ({x:.3}, {y:.3}) is outside the raster extent x ∈ [{x0:.3}, {x1:.3}], y ∈ [{y0:.3}, {y1:.3}]")]
    Outside {
        /// file
        path: String,
        /// point
        x: f64,
        /// point
        y: f64,
        /// extent
        x0: f64,
        /// extent
        x1: f64,
        /// extent
        y0: f64,
        /// extent
        y1: f64,
    },
    /// A sample touches a NODATA cell.
    #[error("{path}: point ({x:.3}, {y:.3}) touches a NODATA cell (column {col}, row {row})")]
    NoData {
        /// file
        path: String,
        /// point
        x: f64,
        /// point
        y: f64,
        /// column
        col: usize,
        /// row
        row: usize,
    },
}
