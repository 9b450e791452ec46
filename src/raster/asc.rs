//! ESRI ASCII grid (`.asc`) reader.
//!
//! Header: `key value` lines, keys case-insensitive — `ncols`, `nrows`, `xllcorner` or
//! `xllcenter`, `yllcorner` or `yllcenter`, `cellsize` (or `dx` and `dy`, as GDAL writes for
//! non-square cells), optional `NODATA_value`. Then `nrows × ncols` numbers, first row =
//! northernmost, separated by any whitespace (rows may wrap over several lines; Windows line
//! endings are fine). Cells equal to `NODATA_value` become NaN (for very large sentinels such as
//! −3.4028e38 (|value| > 1e30) a relative difference below 1e−5 counts as equal, because writers round them).
//!
//! A `.prj` file beside the grid (same stem, `.prj` or `.PRJ`), if present, is stored as
//! [`Crs::wkt`](super::Crs::wkt) and an EPSG code derived from it by [`epsg_from_wkt`](super::epsg_from_wkt).

use std::path::Path;

use super::{Crs, Raster, RasterError};

/// Read an ESRI ASCII grid and its optional `.prj` sidecar.
pub fn read_asc(path: &Path) -> Result<Raster, RasterError> {
    let name = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| RasterError::Format {
        path: name.clone(),
        msg: format!("cannot read the ESRI ASCII grid: {e}"),
    })?;
    let text = String::from_utf8_lossy(&bytes);
    let mut raster = parse_asc(&name, &text)?;
    raster.crs = read_prj_beside(path)?;
    Ok(raster)
}

/// The CRS from a `.prj` file next to `path`, or an unknown CRS if there is none.
pub fn read_prj_beside(path: &Path) -> Result<Crs, RasterError> {
    for ext in ["prj", "PRJ"] {
        let prj = path.with_extension(ext);
        if prj.is_file() {
            let text = std::fs::read(&prj).map_err(|e| RasterError::Format {
                path: prj.display().to_string(),
                msg: format!("cannot read the projection file: {e}"),
            })?;
            return Ok(Crs::from_wkt(&String::from_utf8_lossy(&text)));
        }
    }
    Ok(Crs::default())
}

fn err(path: &str, msg: String) -> RasterError {
    RasterError::Format {
        path: path.to_string(),
        msg,
    }
}

/// Parse the text of an ESRI ASCII grid; `name` is used in messages. The CRS is left unknown.
pub fn parse_asc(name: &str, text: &str) -> Result<Raster, RasterError> {
    const KEYS: &str = "ncols, nrows, xllcorner|xllcenter, yllcorner|yllcenter, \
                        cellsize (or dx and dy), NODATA_value";
    let mut ncols: Option<(usize, usize)> = None; // (value, line)
    let mut nrows: Option<(usize, usize)> = None;
    let mut xll: Option<(f64, bool)> = None; // (value, is_center)
    let mut yll: Option<(f64, bool)> = None;
    let mut cellsize: Option<f64> = None;
    let mut dx: Option<f64> = None;
    let mut dy: Option<f64> = None;
    let mut nodata: Option<f64> = None;

    let mut lines = text.lines().enumerate().peekable();
    let mut header_end_line = 1;
    // Header lines: first token starts with a letter.
    while let Some(&(i, line)) = lines.peek() {
        let lineno = i + 1;
        let mut tok = line.split_whitespace();
        let Some(key) = tok.next() else {
            lines.next();
            continue;
        };
        if !key.starts_with(|c: char| c.is_ascii_alphabetic()) || key.parse::<f64>().is_ok() {
            break;
        }
        lines.next();
        header_end_line = lineno + 1;
        let Some(val) = tok.next() else {
            return Err(err(
                name,
                format!(
                    "line {lineno}: header key '{key}' has no value; expected '{key} <number>'"
                ),
            ));
        };
        let num = |what: &str| -> Result<f64, RasterError> {
            match val.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(err(
                    name,
                    format!("line {lineno}: expected a number for {what}, found '{val}'"),
                )),
            }
        };
        let count = |what: &str| -> Result<usize, RasterError> {
            match val.parse::<usize>() {
                Ok(n) if n > 0 => Ok(n),
                _ => Err(err(
                    name,
                    format!(
                        "line {lineno}: expected a positive whole number for {what}, found '{val}'"
                    ),
                )),
            }
        };
        let positive = |what: &str| -> Result<f64, RasterError> {
            let v = num(what)?;
            if v > 0.0 {
                Ok(v)
            } else {
                Err(err(
                    name,
                    format!("line {lineno}: expected a positive {what}, found '{val}'"),
                ))
            }
        };
        match key.to_ascii_lowercase().as_str() {
            "ncols" => ncols = Some((count("ncols")?, lineno)),
            "nrows" => nrows = Some((count("nrows")?, lineno)),
            "xllcorner" => xll = Some((num("xllcorner")?, false)),
            "xllcenter" | "xllcentre" => xll = Some((num("xllcenter")?, true)),
            "yllcorner" => yll = Some((num("yllcorner")?, false)),
            "yllcenter" | "yllcentre" => yll = Some((num("yllcenter")?, true)),
            "cellsize" => cellsize = Some(positive("cellsize")?),
            "dx" => dx = Some(positive("dx")?),
            "dy" => dy = Some(positive("dy")?),
            "nodata_value" => {
                nodata = Some(val.parse::<f64>().map_err(|_| {
                    err(
                        name,
                        format!("line {lineno}: expected a number for NODATA_value, found '{val}'"),
                    )
                })?)
            }
            _ => {
                return Err(err(
                    name,
                    format!("line {lineno}: unknown header key '{key}'; expected one of {KEYS}"),
                ))
            }
        }
    }
    let missing = |what: &str| {
        err(
            name,
            format!(
                "the header (ending before line {header_end_line}) has no {what}; \
                 an ESRI ASCII grid header needs {KEYS}"
            ),
        )
    };
    let (ncols, _) = ncols.ok_or_else(|| missing("ncols"))?;
    let (nrows, _) = nrows.ok_or_else(|| missing("nrows"))?;
    let (xll, x_center) = xll.ok_or_else(|| missing("xllcorner or xllcenter"))?;
    let (yll, y_center) = yll.ok_or_else(|| missing("yllcorner or yllcenter"))?;
    let (dx, dy) = match (cellsize, dx, dy) {
        (Some(c), None, None) => (c, c),
        (None, Some(dx), Some(dy)) => (dx, dy),
        (Some(c), Some(dx), Some(dy)) if c == dx && c == dy => (c, c),
        (None, None, None) => return Err(missing("cellsize (or dx and dy)")),
        _ => {
            return Err(err(
                name,
                "the header gives an inconsistent cell size; expected either cellsize or both dx and dy"
                    .into(),
            ))
        }
    };
    let n = ncols.checked_mul(nrows).ok_or_else(|| {
        err(
            name,
            format!("ncols × nrows = {ncols} × {nrows} is too large"),
        )
    })?;
    let x_west = if x_center { xll - 0.5 * dx } else { xll };
    let y_south = if y_center { yll - 0.5 * dy } else { yll };
    let y_north = y_south + nrows as f64 * dy;

    let is_nodata = |v: f64| match nodata {
        Some(nd) => v == nd || (nd.abs() > 1e30 && ((v - nd) / nd).abs() < 1e-5),
        None => false,
    };

    // Values. Track per data line counts so that a "one row per line" file with a short or
    // long row is reported at that line.
    // every value takes at least two bytes of text: never reserve more than the text holds
    // (a header claiming 10¹¹ cells is an error below, not an abort; found by fuzzing)
    let mut data = Vec::with_capacity(n.min(text.len() / 2 + 1));
    let mut line_counts: Vec<(usize, usize)> = Vec::with_capacity(nrows.min(text.len() / 2 + 1)); // (line, count)
    let mut last_line = header_end_line;
    for (i, line) in lines {
        let lineno = i + 1;
        let mut count = 0;
        for tok in line.split_whitespace() {
            if data.len() == n {
                return Err(err(
                    name,
                    format!(
                        "line {lineno}: expected {n} values ({nrows} rows of {ncols}), found more: extra value '{tok}'"
                    ),
                ));
            }
            let v: f64 = tok.parse().map_err(|_| {
                let k = data.len();
                err(
                    name,
                    format!(
                        "expected a number, found '{tok}' at line {lineno} (row {}, column {} of the grid)",
                        k / ncols,
                        k % ncols
                    ),
                )
            })?;
            data.push(if is_nodata(v) { f64::NAN } else { v });
            count += 1;
        }
        if count > 0 {
            line_counts.push((lineno, count));
            last_line = lineno;
        }
    }
    if data.len() != n {
        // One row per line? Then name the first line with the wrong count.
        if let Some(&(l, c)) = line_counts.iter().find(|&&(_, c)| c != ncols) {
            if line_counts.len() == nrows
                || line_counts.iter().filter(|(_, c)| *c == ncols).count() * 2 > line_counts.len()
            {
                return Err(err(
                    name,
                    format!("line {l}: expected {ncols} values per row, found {c}"),
                ));
            }
        }
        return Err(err(
            name,
            format!(
                "expected {n} values ({nrows} rows of {ncols} values per row), found {} (data ends at line {last_line})",
                data.len()
            ),
        ));
    }
    Ok(Raster {
        source_name: name.to_string(),
        ncols,
        nrows,
        x_west,
        y_north,
        dx,
        dy,
        data,
        crs: Crs::default(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centre_registration_and_wrapped_rows() {
        let text = "NCOLS 3\r\nNROWS 2\r\nXLLCENTER 1.5\r\nYLLCENTER 10.5\r\nCELLSIZE 1\r\n\
                    NODATA_value -1\r\n1 2\r\n3 4 -1\r\n6\r\n";
        let r = parse_asc("t.asc", text).unwrap();
        assert_eq!((r.ncols, r.nrows), (3, 2));
        assert_eq!(r.x_west, 1.0);
        assert_eq!(r.y_north, 12.0);
        assert_eq!(r.value(2, 0), 3.0);
        assert!(r.value(1, 1).is_nan());
        assert_eq!(r.value(2, 1), 6.0);
    }

    #[test]
    fn dx_dy_header() {
        let text = "ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ndx 2\ndy 3\n5 6\n";
        let r = parse_asc("t.asc", text).unwrap();
        assert_eq!((r.dx, r.dy, r.y_north), (2.0, 3.0, 3.0));
    }

    #[test]
    fn large_nodata_sentinel_is_matched_relatively() {
        let text = "ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\n\
                    nodata_value -3.40282e+38\n-3.4028234663852886e+38 6\n";
        let r = parse_asc("t.asc", text).unwrap();
        assert!(r.value(0, 0).is_nan());
        assert_eq!(r.value(1, 0), 6.0);
    }

    #[test]
    fn errors_name_line_and_expectation() {
        let short_row = "ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3\n4 5\n";
        let e = parse_asc("f.asc", short_row).unwrap_err().to_string();
        assert_eq!(e, "f.asc: line 7: expected 3 values per row, found 2");
        let bad_key = "ncols 3\nnrowz 2\n";
        let e = parse_asc("f.asc", bad_key).unwrap_err().to_string();
        assert!(
            e.starts_with("f.asc: line 2: unknown header key 'nrowz'"),
            "{e}"
        );
        let no_cellsize = "ncols 1\nnrows 1\nxllcorner 0\nyllcorner 0\n1\n";
        let e = parse_asc("f.asc", no_cellsize).unwrap_err().to_string();
        assert!(e.contains("no cellsize"), "{e}");
        let extra = "ncols 1\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n";
        let e = parse_asc("f.asc", extra).unwrap_err().to_string();
        assert!(e.contains("line 6") && e.contains("extra value '2'"), "{e}");
    }
}
