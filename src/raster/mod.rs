//! DEM and initial-field rasters: reading (ESRI ASCII, GeoTIFF, NetCDF), bilinear sampling,
//! GeoTIFF writing, coordinate reference systems.
//!
//! Convention: cell-centred values, row 0 is the **northern** row, `data` is row-major.
//! A NODATA cell is stored as NaN.
//!
//! Reading ([`Raster::read`]) dispatches on the file extension: `.asc` (ESRI ASCII grid,
//! [`asc`]), `.tif`/`.tiff` (GeoTIFF, [`geotiff`]), `.nc` (NetCDF/CF grid, [`netcdf_grid`]).
//!
//! Sampling ([`Raster::bilinear`]) interpolates bilinearly between the four nearest cell
//! centres. In the half-cell strip between the outermost cell centres and the raster edge the
//! sample is clamped to the edge cells (constant extrapolation across the strip, so the value
//! on the raster edge equals the value of the adjacent edge-cell centres, interpolated along
//! the edge). The bed of a mesh cell is [`Raster::triangle_average`]: the mean of the bilinear
//! samples at the three edge midpoints, which is exact for linear fields and second-order
//! accurate for smooth ones.

use std::path::Path;

use thiserror::Error;

pub mod asc;
pub mod geotiff;
pub mod netcdf_grid;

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

impl Raster {
    /// Read a raster, choosing the format by the file extension (case-insensitive):
    /// `.asc` ESRI ASCII grid, `.tif`/`.tiff` GeoTIFF, `.nc` NetCDF (first suitable 2D
    /// variable, see [`Raster::read_netcdf`]).
    pub fn read(path: &Path) -> Result<Raster, RasterError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .unwrap_or_default();
        match ext.as_str() {
            "asc" => asc::read_asc(path),
            "tif" | "tiff" => geotiff::read_geotiff(path),
            "nc" | "nc4" | "cdf" => netcdf_grid::read_netcdf(path, None),
            _ => Err(RasterError::Format {
                path: path.display().to_string(),
                msg: format!(
                    "unknown raster file extension '{ext}'; expected .asc (ESRI ASCII grid), \
                     .tif/.tiff (GeoTIFF) or .nc (NetCDF)"
                ),
            }),
        }
    }

    /// Read a grid from a NetCDF file: the variable `var` if given, otherwise the first
    /// variable with dimensions (y, x) or (lat, lon). See [`netcdf_grid`].
    pub fn read_netcdf(path: &Path, var: Option<&str>) -> Result<Raster, RasterError> {
        netcdf_grid::read_netcdf(path, var)
    }

    /// Extent `[xmin, ymin, xmax, ymax]` of the cells (outer cell edges, not centres).
    pub fn extent(&self) -> [f64; 4] {
        [
            self.x_west,
            self.y_north - self.nrows as f64 * self.dy,
            self.x_west + self.ncols as f64 * self.dx,
            self.y_north,
        ]
    }

    /// Value of cell (`col`, `row`) (row 0 = north); NaN for NODATA.
    ///
    /// Panics if `col >= ncols` or `row >= nrows` (like slice indexing).
    pub fn value(&self, col: usize, row: usize) -> f64 {
        assert!(
            col < self.ncols && row < self.nrows,
            "{}: cell (column {col}, row {row}) is outside the {}×{} raster",
            self.source_name,
            self.ncols,
            self.nrows
        );
        self.data[row * self.ncols + col]
    }

    /// World coordinates of the centre of cell (`col`, `row`).
    pub fn cell_center(&self, col: usize, row: usize) -> [f64; 2] {
        [
            self.x_west + (col as f64 + 0.5) * self.dx,
            self.y_north - (row as f64 + 0.5) * self.dy,
        ]
    }

    /// Number of NODATA (NaN) cells.
    pub fn nodata_count(&self) -> usize {
        self.data.iter().filter(|v| v.is_nan()).count()
    }

    /// Smallest and largest value over the cells that have data; `None` if all are NODATA.
    pub fn min_max(&self) -> Option<(f64, f64)> {
        let mut it = self.data.iter().copied().filter(|v| !v.is_nan());
        let first = it.next()?;
        Some(it.fold((first, first), |(lo, hi), v| (lo.min(v), hi.max(v))))
    }

    /// Bilinear interpolation of the cell-centred values at world point (`x`, `y`).
    ///
    /// * Between cell centres: the usual bilinear blend of the four surrounding centres.
    /// * In the half-cell strip between the outermost centres and the raster edge the
    ///   fractional position is clamped to the edge cells (no extrapolation): e.g. west of
    ///   the first column's centres the result is interpolated in y only along column 0.
    /// * Points outside [`Raster::extent`] (edges included in the raster) give
    ///   [`RasterError::Outside`].
    /// * If a cell that carries a non-zero weight is NODATA the result is
    ///   [`RasterError::NoData`] naming that cell (exactly at a cell centre only that cell is
    ///   used).
    ///
    /// A fractional index within the floating-point rounding error of the coordinate
    /// arithmetic (8 ε · |coordinate| / cell size) of a whole index is snapped to it, so
    /// sampling at [`Raster::cell_center`] returns exactly that cell's value.
    pub fn bilinear(&self, x: f64, y: f64) -> Result<f64, RasterError> {
        let [x0, y0, x1, y1] = self.extent();
        if !(x >= x0 && x <= x1 && y >= y0 && y <= y1) {
            return Err(RasterError::Outside {
                path: self.source_name.clone(),
                x,
                y,
                x0,
                x1,
                y0,
                y1,
            });
        }
        // Fractional column/row index of the point in "cell-centre" coordinates, snapped to a
        // whole index when it is within the rounding error of the coordinate arithmetic (so
        // that a cell centre from `cell_center` samples exactly that cell).
        let snap = |t: f64, scale: f64| {
            let tol = 8.0 * f64::EPSILON * scale;
            if (t - t.round()).abs() <= tol {
                t.round()
            } else {
                t
            }
        };
        let u = snap(
            (x - self.x_west) / self.dx - 0.5,
            (x.abs() + self.x_west.abs()) / self.dx + 1.0,
        )
        .clamp(0.0, (self.ncols - 1) as f64);
        let v = snap(
            (self.y_north - y) / self.dy - 0.5,
            (y.abs() + self.y_north.abs()) / self.dy + 1.0,
        )
        .clamp(0.0, (self.nrows - 1) as f64);
        let c0 = (u.floor() as usize).min(self.ncols.saturating_sub(2));
        let r0 = (v.floor() as usize).min(self.nrows.saturating_sub(2));
        let fu = u - c0 as f64;
        let fv = v - r0 as f64;
        let mut sum = 0.0;
        for (dr, wr) in [(0usize, 1.0 - fv), (1, fv)] {
            for (dc, wc) in [(0usize, 1.0 - fu), (1, fu)] {
                let w = wr * wc;
                if w == 0.0 {
                    continue;
                }
                let (col, row) = (c0 + dc, r0 + dr);
                let z = self.data[row * self.ncols + col];
                if z.is_nan() {
                    return Err(RasterError::NoData {
                        path: self.source_name.clone(),
                        x,
                        y,
                        col,
                        row,
                    });
                }
                sum += w * z;
            }
        }
        Ok(sum)
    }

    /// Bed value of a triangle given by its three corners in world coordinates: the mean of
    /// the bilinear samples ([`Raster::bilinear`]) at the three edge midpoints.
    ///
    /// The edge-midpoint rule is exact for linear fields (it equals the value at the
    /// centroid and the triangle mean) and integrates quadratics exactly, so it is second
    /// order for a smooth (e.g. bilinear) bed. Any sample error (outside, NODATA) is returned.
    pub fn triangle_average(&self, tri: [[f64; 2]; 3]) -> Result<f64, RasterError> {
        let mut sum = 0.0;
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            sum += self.bilinear(0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]))?;
        }
        Ok(sum / 3.0)
    }
}

impl Crs {
    /// A CRS from WKT (or old-style ESRI `.prj`) text, with the EPSG code derived by
    /// [`epsg_from_wkt`] where recognisable.
    pub fn from_wkt(text: &str) -> Crs {
        let text = text.trim();
        Crs {
            epsg: epsg_from_wkt(text),
            wkt: (!text.is_empty()).then(|| text.to_string()),
        }
    }

    /// True when neither an EPSG code nor WKT is known.
    pub fn is_unknown(&self) -> bool {
        self.epsg.is_none() && self.wkt.is_none()
    }
}

/// A warning text when two CRS are both known (both carry an EPSG code) and the codes
/// differ; `None` when they agree or when either is unknown (no EPSG code — WKT texts are not
/// compared, since equivalent WKT can be written in many ways).
pub fn crs_disagreement(a: &Crs, b: &Crs) -> Option<String> {
    match (a.epsg, b.epsg) {
        (Some(ea), Some(eb)) if ea != eb => Some(format!(
            "coordinate reference systems differ: EPSG:{ea} versus EPSG:{eb}; \
             coordinates are not reprojected, so the data sets will not line up"
        )),
        _ => None,
    }
}

/// Derive an EPSG code from WKT (WKT1 OGC or ESRI, WKT2) or old-style ESRI `.prj` text.
///
/// Recognised, in this order:
/// 1. an authority tag of the root object: `AUTHORITY["EPSG","nnnn"]` (WKT1) or
///    `ID["EPSG",nnnn]` (WKT2) as the last element before the final `]`;
/// 2. UTM zone names on WGS 84 (`WGS_1984_UTM_Zone_56S`, `WGS 84 / UTM zone 13N`) → 326zz
///    (north) / 327zz (south); NAD83 (north, zones 1–23) → 269zz; NAD27 (north, zones 1–22)
///    → 267zz; ETRS89 (zones 28–38) → 258zz;
/// 3. old-style ESRI `.prj` key/value text (`Projection UTM`, `Zone 56`, `Datum WGS84`,
///    `Yshift 10000000` or a negative zone for the southern hemisphere);
/// 4. a purely geographic WGS 84 definition (`GEOGCS["GCS_WGS_1984"` / `"WGS 84"` without a
///    `PROJCS`) → 4326.
pub fn epsg_from_wkt(text: &str) -> Option<u32> {
    let t = text.trim();
    if t.is_empty() {
        return None;
    }
    if let Some(code) = root_authority(t) {
        return Some(code);
    }
    let lower = t.to_ascii_lowercase();
    let is_wkt = t.contains('[');
    if is_wkt {
        // Name of the projected CRS (first quoted string after PROJCS[ / PROJCRS[).
        let name = ["projcs[", "projcrs[", "projectedcrs["]
            .iter()
            .find_map(|k| lower.find(k).map(|i| i + k.len()))
            .and_then(|i| {
                let rest = &lower[i..];
                let a = rest.find('"')?;
                let b = rest[a + 1..].find('"')?;
                Some(rest[a + 1..a + 1 + b].to_string())
            });
        match name {
            Some(name) => utm_epsg_from_name(&name, &lower),
            None => {
                let wgs84 = lower.contains("gcs_wgs_1984")
                    || lower.contains("\"wgs 84\"")
                    || lower.contains("\"wgs84\"");
                wgs84.then_some(4326)
            }
        }
    } else {
        esri_old_prj_epsg(&lower)
    }
}

/// `AUTHORITY["EPSG","nnnn"]` or `ID["EPSG",nnnn]` belonging to the root WKT object.
fn root_authority(t: &str) -> Option<u32> {
    let upper = t.to_ascii_uppercase();
    let (start, key_len) = ["AUTHORITY[", "ID["]
        .iter()
        .filter_map(|k| upper.rfind(k).map(|i| (i, k.len())))
        .max_by_key(|&(i, _)| i)?;
    let inner_start = start + key_len;
    let close = upper[inner_start..].find(']')? + inner_start;
    // Only the root's tag: after it nothing but closing brackets.
    if !upper[close + 1..]
        .chars()
        .all(|c| c == ']' || c.is_whitespace())
    {
        return None;
    }
    let mut parts = upper[inner_start..close].split(',');
    let auth = parts.next()?.trim().trim_matches('"');
    let code = parts.next()?.trim().trim_matches('"');
    if auth != "EPSG" {
        return None;
    }
    code.parse().ok()
}

/// EPSG code of a UTM projected CRS from its name, e.g. `wgs_1984_utm_zone_56s`.
fn utm_epsg_from_name(name: &str, whole: &str) -> Option<u32> {
    let i = name.find("utm")?;
    let rest = &name[i + 3..];
    let rest = rest.trim_start_matches(|c: char| !c.is_ascii_digit());
    let digits: String = rest.chars().take_while(|c| c.is_ascii_digit()).collect();
    let zone: u32 = digits.parse().ok()?;
    let hemi = rest[digits.len()..].chars().next();
    let south = match hemi {
        Some('s') => true,
        Some('n') => false,
        _ => {
            // e.g. "UTM Zone 33, Northern Hemisphere"
            if name.contains("south") {
                true
            } else if name.contains("north") {
                false
            } else {
                return None;
            }
        }
    };
    if !(1..=60).contains(&zone) {
        return None;
    }
    let datum = if name.contains("wgs_1984") || name.contains("wgs 84") || name.contains("wgs84") {
        "wgs84"
    } else if name.contains("nad83") || name.contains("nad_1983") || name.contains("nad 83") {
        "nad83"
    } else if name.contains("nad27") || name.contains("nad_1927") || name.contains("nad 27") {
        "nad27"
    } else if name.contains("etrs") {
        "etrs89"
    } else if whole.contains("wgs_1984") || whole.contains("\"wgs 84\"") {
        "wgs84"
    } else {
        return None;
    };
    match (datum, south) {
        ("wgs84", false) => Some(32600 + zone),
        ("wgs84", true) => Some(32700 + zone),
        ("nad83", false) if zone <= 23 => Some(26900 + zone),
        ("nad27", false) if zone <= 22 => Some(26700 + zone),
        ("etrs89", false) if (28..=38).contains(&zone) => Some(25800 + zone),
        _ => None,
    }
}

/// Old-style ESRI `.prj` (lines `Projection UTM`, `Zone 56`, `Datum WGS84`, `Yshift …`).
fn esri_old_prj_epsg(lower: &str) -> Option<u32> {
    let mut projection = None;
    let mut zone: Option<i32> = None;
    let mut datum = None;
    let mut yshift = 0.0;
    for line in lower.lines() {
        let mut it = line.split_whitespace();
        let (Some(k), Some(v)) = (it.next(), it.next()) else {
            continue;
        };
        match k {
            "projection" => projection = Some(v.to_string()),
            "zone" => zone = v.parse().ok(),
            "datum" => datum = Some(v.to_string()),
            "yshift" => yshift = v.parse().unwrap_or(0.0),
            _ => {}
        }
    }
    match projection.as_deref() {
        Some("utm") => {
            let z = zone?;
            let south = z < 0 || yshift == 10_000_000.0;
            let zone = z.unsigned_abs();
            if !(1..=60).contains(&zone) {
                return None;
            }
            match datum.as_deref() {
                Some("wgs84") => Some(if south { 32700 } else { 32600 } + zone),
                Some("nad83") if !south && zone <= 23 => Some(26900 + zone),
                Some("nad27") if !south && zone <= 22 => Some(26700 + zone),
                _ => None,
            }
        }
        Some("geographic") if datum.as_deref() == Some("wgs84") => Some(4326),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(ncols: usize, nrows: usize, f: impl Fn(f64, f64) -> f64) -> Raster {
        let mut r = Raster {
            source_name: "test".into(),
            ncols,
            nrows,
            x_west: 10.0,
            y_north: 50.0,
            dx: 2.0,
            dy: 4.0,
            data: vec![0.0; ncols * nrows],
            crs: Crs::default(),
        };
        for row in 0..nrows {
            for col in 0..ncols {
                let [x, y] = r.cell_center(col, row);
                r.data[row * ncols + col] = f(x, y);
            }
        }
        r
    }

    #[test]
    fn extent_and_centres() {
        let r = grid(3, 2, |x, _| x);
        assert_eq!(r.extent(), [10.0, 42.0, 16.0, 50.0]);
        assert_eq!(r.cell_center(0, 0), [11.0, 48.0]);
        assert_eq!(r.cell_center(2, 1), [15.0, 44.0]);
        assert_eq!(r.value(2, 1), 15.0);
    }

    #[test]
    fn bilinear_clamps_in_edge_strip_and_rejects_outside() {
        let r = grid(3, 2, |x, y| x + 10.0 * y);
        // corner of the raster: clamped to the corner cell's value
        assert_eq!(r.bilinear(10.0, 50.0).unwrap(), 11.0 + 480.0);
        // west strip, between the two rows' centres: interpolated in y only
        let z = r.bilinear(10.5, 46.0).unwrap();
        assert!((z - (11.0 + 460.0)).abs() < 1e-12, "{z}");
        assert!(matches!(
            r.bilinear(9.999, 46.0),
            Err(RasterError::Outside { .. })
        ));
        assert!(matches!(
            r.bilinear(12.0, 50.001),
            Err(RasterError::Outside { .. })
        ));
        assert!(matches!(
            r.bilinear(f64::NAN, 46.0),
            Err(RasterError::Outside { .. })
        ));
    }

    #[test]
    fn bilinear_nodata_names_the_cell() {
        let mut r = grid(3, 3, |x, y| x + y);
        r.data[4] = f64::NAN; // column 1, row 1
        match r.bilinear(12.5, 45.0) {
            Err(RasterError::NoData { col: 1, row: 1, .. }) => {}
            other => panic!("{other:?}"),
        }
        // exactly at the centre of a neighbour, the NaN cell has zero weight
        let [x, y] = r.cell_center(0, 1);
        assert_eq!(r.bilinear(x, y).unwrap(), x + y);
    }

    #[test]
    fn single_cell_raster() {
        let r = grid(1, 1, |_, _| 7.5);
        assert_eq!(r.bilinear(10.3, 47.0).unwrap(), 7.5);
    }

    #[test]
    fn epsg_from_various_wkt() {
        let esri = r#"PROJCS["WGS_1984_UTM_Zone_56S",GEOGCS["GCS_WGS_1984",DATUM["D_WGS_1984",SPHEROID["WGS_1984",6378137.0,298.257223563]],PRIMEM["Greenwich",0.0],UNIT["Degree",0.0174532925199433]],PROJECTION["Transverse_Mercator"],PARAMETER["False_Easting",500000.0],PARAMETER["False_Northing",10000000.0],PARAMETER["Central_Meridian",153.0],PARAMETER["Scale_Factor",0.9996],PARAMETER["Latitude_Of_Origin",0.0],UNIT["Meter",1.0]]"#;
        assert_eq!(epsg_from_wkt(esri), Some(32756));
        let ogc = r#"PROJCS["WGS 84 / UTM zone 13N",GEOGCS["WGS 84",DATUM["WGS_1984",SPHEROID["WGS 84",6378137,298.257223563,AUTHORITY["EPSG","7030"]],AUTHORITY["EPSG","6326"]],PRIMEM["Greenwich",0],UNIT["degree",0.0174532925199433],AUTHORITY["EPSG","4326"]],PROJECTION["Transverse_Mercator"],UNIT["metre",1,AUTHORITY["EPSG","9001"]],AUTHORITY["EPSG","32613"]]"#;
        assert_eq!(epsg_from_wkt(ogc), Some(32613));
        // a root authority wins over the name
        let tagged = r#"PROJCS["Some local grid",GEOGCS["x"],AUTHORITY["EPSG","2193"]]"#;
        assert_eq!(epsg_from_wkt(tagged), Some(2193));
        // a nested authority alone is not the root's
        let nested = r#"PROJCS["Local",GEOGCS["WGS 84",AUTHORITY["EPSG","4326"]],UNIT["metre",1]]"#;
        assert_eq!(epsg_from_wkt(nested), None);
        let wkt2 = r#"PROJCRS["WGS 84 / UTM zone 33N",BASEGEOGCRS["WGS 84"],ID["EPSG",32633]]"#;
        assert_eq!(epsg_from_wkt(wkt2), Some(32633));
        assert_eq!(
            epsg_from_wkt(r#"PROJCS["NAD83 / UTM zone 10N",GEOGCS["NAD83"]]"#),
            Some(26910)
        );
        assert_eq!(
            epsg_from_wkt(r#"GEOGCS["GCS_WGS_1984",DATUM["D_WGS_1984"]]"#),
            Some(4326)
        );
        let old = "Projection    UTM\r\nZone          56\r\nDatum         WGS84\r\nYshift        10000000\r\n";
        assert_eq!(epsg_from_wkt(old), Some(32756));
        let old_n = "Projection UTM\nZone 13\nDatum WGS84\nYshift 0\n";
        assert_eq!(epsg_from_wkt(old_n), Some(32613));
        assert_eq!(epsg_from_wkt("garbage"), None);
    }

    #[test]
    fn crs_disagreement_only_when_both_known() {
        let a = Crs {
            epsg: Some(32613),
            wkt: None,
        };
        let b = Crs {
            epsg: Some(32756),
            wkt: None,
        };
        let msg = crs_disagreement(&a, &b).unwrap();
        assert!(msg.contains("32613") && msg.contains("32756"), "{msg}");
        assert_eq!(crs_disagreement(&a, &a.clone()), None);
        assert_eq!(crs_disagreement(&a, &Crs::default()), None);
    }
}
