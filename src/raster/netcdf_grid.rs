//! NetCDF (CF / GMT / GDAL style) grid reader.
//!
//! * Variable: the one named by the caller, otherwise the first numeric variable whose last two
//!   dimensions are a y-like and an x-like dimension (any leading dimensions, e.g. `time`, must
//!   have length 1). A dimension is y-like if it is called `y`, `lat`, `latitude`, `rlat`,
//!   `northing`, or its coordinate variable has `axis = "Y"`, `standard_name =
//!   projection_y_coordinate | latitude | grid_latitude` or `units = degrees_north`; x-like
//!   likewise. Either dimension order, (y, x) or (x, y), is accepted.
//! * Coordinates: the 1D coordinate variables (same name as the dimension) give the cell
//!   centres. They may run either way (ascending or descending) but must be uniformly spaced:
//!   every coordinate within 0.001 cell (plus the storage rounding of the coordinate type) of
//!   the uniform grid through the first and last — otherwise an error. Rows are reordered so
//!   that row 0 is north and column 0 west.
//! * Missing data: values equal to `_FillValue` or to any `missing_value` become NaN; without
//!   `_FillValue` the netCDF default fill of the type (not for 8-bit types) is NODATA, as CF
//!   prescribes. Packed data are unpacked with `scale_factor`/`add_offset`.
//! * CRS: the variable's `grid_mapping` attribute names a variable whose `epsg_code`
//!   ("EPSG:nnnn" or a number), `epsg`, or WKT in `crs_wkt`/`spatial_ref` (EPSG code derived
//!   by [`epsg_from_wkt`](super::epsg_from_wkt)) are used.

use std::path::Path;

use netcdf::types::{FloatType, IntType, NcVariableType};
use netcdf::{AttributeValue, Variable};

use super::{Crs, Raster, RasterError};

#[derive(Clone, Copy, PartialEq, Debug)]
enum Axis {
    X,
    Y,
}

/// Read a grid variable (named `var`, or the first suitable one) from a NetCDF file.
pub fn read_netcdf(path: &Path, var: Option<&str>) -> Result<Raster, RasterError> {
    let name = path.display().to_string();
    let fail = |msg: String| RasterError::Format {
        path: name.clone(),
        msg,
    };
    if !path.is_file() {
        return Err(fail("cannot open the NetCDF file: no such file".into()));
    }
    let file = netcdf::open(path).map_err(|e| fail(format!("cannot open as NetCDF: {e}")))?;

    let var = match var {
        Some(v) => {
            let found = file.variable(v).ok_or_else(|| {
                let names: Vec<String> = file.variables().map(|v| v.name()).collect();
                fail(format!(
                    "no variable '{v}'; the file has variables {}",
                    names.join(", ")
                ))
            })?;
            grid_axes(&file, &found).map_err(|why| fail(format!("variable '{v}': {why}")))?;
            found
        }
        None => file
            .variables()
            .find(|v| grid_axes(&file, v).is_ok())
            .ok_or_else(|| {
                let names: Vec<String> = file
                    .variables()
                    .map(|v| {
                        let dims: Vec<String> = v.dimensions().iter().map(|d| d.name()).collect();
                        format!("{}({})", v.name(), dims.join(", "))
                    })
                    .collect();
                fail(format!(
                    "no grid variable with dimensions (y, x) or (lat, lon) found; variables: {}",
                    names.join(", ")
                ))
            })?,
    };
    let vname = var.name();
    let (first_axis, dim_a, dim_b) =
        grid_axes(&file, &var).map_err(|why| fail(format!("variable '{vname}': {why}")))?;
    let (ydim, xdim) = if first_axis == Axis::Y {
        (dim_a, dim_b)
    } else {
        (dim_b, dim_a)
    };
    let xs = read_coordinate(&file, &xdim).map_err(|e| fail(format!("variable '{vname}': {e}")))?;
    let ys = read_coordinate(&file, &ydim).map_err(|e| fail(format!("variable '{vname}': {e}")))?;
    let (nx, ny) = (xs.values.len(), ys.values.len());
    let dx = xs.spacing.abs();
    let dy = ys.spacing.abs();
    let x_asc = xs.spacing > 0.0;
    let y_desc = ys.spacing < 0.0;
    let x_west = xs.values[0].min(xs.values[nx - 1]) - 0.5 * dx;
    let y_north = ys.values[0].max(ys.values[ny - 1]) + 0.5 * dy;

    // Values and missing-data rules.
    let raw: Vec<f64> = var
        .get_values::<f64, _>(..)
        .map_err(|e| fail(format!("cannot read variable '{vname}': {e}")))?;
    if raw.len() != nx * ny {
        return Err(fail(format!(
            "variable '{vname}' holds {} values, expected {nx} × {ny}",
            raw.len()
        )));
    }
    let attr_nums = |a: &str| -> Vec<f64> {
        var.attribute_value(a)
            .and_then(|r| r.ok())
            .map(attr_to_f64s)
            .unwrap_or_default()
    };
    let mut missing = attr_nums("_FillValue");
    if missing.is_empty() {
        if let Some(f) = default_fill(&var.vartype()) {
            missing.push(f);
        }
    }
    missing.extend(attr_nums("missing_value"));
    let scale = attr_nums("scale_factor").first().copied().unwrap_or(1.0);
    let offset = attr_nums("add_offset").first().copied().unwrap_or(0.0);

    let mut data = Vec::with_capacity(nx * ny);
    for r in 0..ny {
        let iy = if y_desc { r } else { ny - 1 - r };
        for c in 0..nx {
            let ix = if x_asc { c } else { nx - 1 - c };
            let k = if first_axis == Axis::Y {
                iy * nx + ix
            } else {
                ix * ny + iy
            };
            let v = raw[k];
            data.push(if v.is_nan() || missing.contains(&v) {
                f64::NAN
            } else {
                v * scale + offset
            });
        }
    }

    let crs = grid_mapping_crs(&file, &var);
    Ok(Raster {
        source_name: name.clone(),
        ncols: nx,
        nrows: ny,
        x_west,
        y_north,
        dx,
        dy,
        data,
        crs,
    })
}

fn attr_to_f64s(v: AttributeValue) -> Vec<f64> {
    use AttributeValue as A;
    match v {
        A::Uchar(x) => vec![x.into()],
        A::Schar(x) => vec![x.into()],
        A::Ushort(x) => vec![x.into()],
        A::Short(x) => vec![x.into()],
        A::Uint(x) => vec![x.into()],
        A::Int(x) => vec![x.into()],
        A::Ulonglong(x) => vec![x as f64],
        A::Longlong(x) => vec![x as f64],
        A::Float(x) => vec![x.into()],
        A::Double(x) => vec![x],
        A::Uchars(x) => x.into_iter().map(f64::from).collect(),
        A::Schars(x) => x.into_iter().map(f64::from).collect(),
        A::Ushorts(x) => x.into_iter().map(f64::from).collect(),
        A::Shorts(x) => x.into_iter().map(f64::from).collect(),
        A::Uints(x) => x.into_iter().map(f64::from).collect(),
        A::Ints(x) => x.into_iter().map(f64::from).collect(),
        A::Ulonglongs(x) => x.into_iter().map(|v| v as f64).collect(),
        A::Longlongs(x) => x.into_iter().map(|v| v as f64).collect(),
        A::Floats(x) => x.into_iter().map(f64::from).collect(),
        A::Doubles(x) => x,
        A::Str(_) | A::Strs(_) => Vec::new(),
    }
}

fn attr_string(var: &Variable, name: &str) -> Option<String> {
    match var.attribute_value(name)?.ok()? {
        AttributeValue::Str(s) => Some(s),
        AttributeValue::Strs(v) => Some(v.join("")),
        _ => None,
    }
}

/// netCDF default fill value of a type (`NC_FILL_*`), none for 8-bit types.
fn default_fill(t: &NcVariableType) -> Option<f64> {
    match t {
        NcVariableType::Float(FloatType::F32) => Some(9.969_209_968_386_869e36_f32 as f64),
        NcVariableType::Float(FloatType::F64) => Some(9.969_209_968_386_869e36),
        NcVariableType::Int(IntType::I16) => Some(-32767.0),
        NcVariableType::Int(IntType::U16) => Some(65535.0),
        NcVariableType::Int(IntType::I32) => Some(-2147483647.0),
        NcVariableType::Int(IntType::U32) => Some(4294967295.0),
        _ => None,
    }
}

/// Axis of a dimension from its name or its coordinate variable's attributes.
fn axis_of(file: &netcdf::File, dim: &str) -> Option<Axis> {
    let lower = dim.to_ascii_lowercase();
    match lower.as_str() {
        "y" | "lat" | "latitude" | "rlat" | "northing" | "nlat" => return Some(Axis::Y),
        "x" | "lon" | "longitude" | "rlon" | "easting" | "nlon" => return Some(Axis::X),
        _ => {}
    }
    let cv = file.variable(dim)?;
    let axis = attr_string(&cv, "axis")
        .unwrap_or_default()
        .to_ascii_uppercase();
    let sn = attr_string(&cv, "standard_name").unwrap_or_default();
    let units = attr_string(&cv, "units")
        .unwrap_or_default()
        .to_ascii_lowercase();
    if axis == "Y"
        || matches!(
            sn.as_str(),
            "projection_y_coordinate" | "latitude" | "grid_latitude"
        )
        || units == "degrees_north"
    {
        Some(Axis::Y)
    } else if axis == "X"
        || matches!(
            sn.as_str(),
            "projection_x_coordinate" | "longitude" | "grid_longitude"
        )
        || units == "degrees_east"
    {
        Some(Axis::X)
    } else {
        None
    }
}

/// If `var` is a grid: the axis of its second-to-last dimension and the names of its last two
/// dimensions. Otherwise why not.
fn grid_axes(file: &netcdf::File, var: &Variable) -> Result<(Axis, String, String), String> {
    match var.vartype() {
        NcVariableType::Int(_) | NcVariableType::Float(_) => {}
        t => return Err(format!("expected a numeric variable, found type {t:?}")),
    }
    let dims = var.dimensions();
    if dims.len() < 2 {
        return Err(format!(
            "expected 2 dimensions (y, x), found {}",
            dims.len()
        ));
    }
    let n = dims.len();
    for d in &dims[..n - 2] {
        if d.len() != 1 {
            return Err(format!(
                "extra dimension '{}' has length {}; only length-1 leading dimensions are accepted",
                d.name(),
                d.len()
            ));
        }
    }
    let (a, b) = (dims[n - 2].name(), dims[n - 1].name());
    match (axis_of(file, &a), axis_of(file, &b)) {
        (Some(Axis::Y), Some(Axis::X)) => Ok((Axis::Y, a, b)),
        (Some(Axis::X), Some(Axis::Y)) => Ok((Axis::X, a, b)),
        _ => Err(format!(
            "dimensions ({a}, {b}) are not recognised as (y, x) or (lat, lon)"
        )),
    }
}

struct Coordinate {
    values: Vec<f64>,
    /// Signed uniform spacing (last − first)/(n − 1).
    spacing: f64,
}

fn read_coordinate(file: &netcdf::File, dim: &str) -> Result<Coordinate, String> {
    let cv = file
        .variable(dim)
        .ok_or_else(|| format!("dimension '{dim}' has no coordinate variable '{dim}'"))?;
    if cv.dimensions().len() != 1 {
        return Err(format!(
            "coordinate variable '{dim}' has {} dimensions, expected 1",
            cv.dimensions().len()
        ));
    }
    let values: Vec<f64> = cv
        .get_values::<f64, _>(..)
        .map_err(|e| format!("cannot read coordinate variable '{dim}': {e}"))?;
    let n = values.len();
    if n < 2 {
        return Err(format!(
            "coordinate '{dim}' has {n} value(s); at least 2 are needed to know the cell size"
        ));
    }
    if values.iter().any(|v| !v.is_finite()) {
        return Err(format!("coordinate '{dim}' has non-finite values"));
    }
    let spacing = (values[n - 1] - values[0]) / (n - 1) as f64;
    if spacing == 0.0 {
        return Err(format!("coordinate '{dim}' has zero spacing"));
    }
    let eps = match cv.vartype() {
        NcVariableType::Float(FloatType::F32) => f32::EPSILON as f64,
        _ => f64::EPSILON,
    };
    let magnitude = values[0].abs().max(values[n - 1].abs());
    let tol = 1e-3 * spacing.abs() + 4.0 * eps * magnitude;
    for (i, &v) in values.iter().enumerate() {
        let expected = values[0] + i as f64 * spacing;
        if (v - expected).abs() > tol {
            return Err(format!(
                "coordinate '{dim}' is not uniformly spaced: value {i} is {v}, expected {expected} \
                 for spacing {spacing} (tolerance {tol:.3e})"
            ));
        }
    }
    Ok(Coordinate { values, spacing })
}

/// "EPSG:nnnn" anywhere in a string (case-insensitive), or a bare number.
fn epsg_in_text(s: &str) -> Option<u32> {
    let t = s.trim();
    if let Ok(n) = t.parse::<u32>() {
        return Some(n);
    }
    let upper = t.to_ascii_uppercase();
    let i = upper.find("EPSG:")? + 5;
    let digits: String = upper[i..]
        .trim_start()
        .chars()
        .take_while(|c| c.is_ascii_digit())
        .collect();
    digits.parse().ok()
}

fn grid_mapping_crs(file: &netcdf::File, var: &Variable) -> Crs {
    let Some(gm) = attr_string(var, "grid_mapping") else {
        return Crs::default();
    };
    // CF 1.7 extended form "crs: x y" — the first name is the grid-mapping variable.
    let gm_name = gm
        .split_whitespace()
        .next()
        .unwrap_or("")
        .trim_end_matches(':');
    let Some(gv) = file.variable(gm_name) else {
        return Crs::default();
    };
    let wkt = attr_string(&gv, "crs_wkt").or_else(|| attr_string(&gv, "spatial_ref"));
    let mut crs = wkt.as_deref().map(Crs::from_wkt).unwrap_or_default();
    let explicit =
        ["epsg_code", "epsg"]
            .iter()
            .find_map(|a| match gv.attribute_value(a)?.ok()? {
                AttributeValue::Str(s) => epsg_in_text(&s),
                other => attr_to_f64s(other)
                    .first()
                    .filter(|v| v.fract() == 0.0 && **v > 0.0)
                    .map(|&v| v as u32),
            });
    if explicit.is_some() {
        crs.epsg = explicit;
    }
    crs
}
