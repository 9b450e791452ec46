//! GeoTIFF reader (one band) built on the `tiff` crate.
//!
//! * Samples: float32/float64, int8/16/32, uint8/16/32 (DEMs), strips or tiles, with every
//!   compression the `tiff` crate decodes (none, deflate, LZW, PackBits; horizontal and
//!   floating-point predictors). Only the first image (IFD) is read; it must have one sample
//!   per pixel.
//! * Georeferencing: `ModelTiepointTag` (33922) + `ModelPixelScaleTag` (33550), or a
//!   `ModelTransformationTag` (34264) without rotation. With `GTRasterTypeGeoKey` (1025) =
//!   RasterPixelIsPoint (2) the tie point refers to the *centre* of the pixel, so the grid is
//!   shifted by half a cell (GDAL's convention); RasterPixelIsArea (1, the default) ties the
//!   pixel's upper-left corner. A negative y scale (rows stored south to north) is flipped.
//! * CRS: `ProjectedCSTypeGeoKey` (3072), else `GeographicTypeGeoKey` (2048), from the
//!   GeoKeyDirectory (34735), as the EPSG code (32767 = user-defined is ignored).
//! * `GDAL_NODATA` (42113, ASCII): cells equal to it (compared in the sample type) become NaN.

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use tiff::decoder::{Decoder, DecodingResult, Limits};
use tiff::tags::Tag;
use tiff::ColorType;

use super::{Crs, Raster, RasterError};

/// GeoKey ids used here.
const GT_RASTER_TYPE: u16 = 1025;
const GEOGRAPHIC_TYPE: u16 = 2048;
const PROJECTED_CS_TYPE: u16 = 3072;
const USER_DEFINED: u16 = 32767;

/// Read a single-band GeoTIFF.
pub fn read_geotiff(path: &Path) -> Result<Raster, RasterError> {
    let name = path.display().to_string();
    let fail = |msg: String| RasterError::Format {
        path: name.clone(),
        msg,
    };
    let file = File::open(path).map_err(|e| fail(format!("cannot open the GeoTIFF: {e}")))?;
    // Bound every buffer by what the file can hold: no compression the decoder knows expands
    // data more than ~2700 times, so a header claiming a larger image is an error, not an
    // allocation of terabytes (found by fuzzing).
    let file_len = file
        .metadata()
        .map(|m| m.len() as usize)
        .unwrap_or(usize::MAX);
    let mut limits = Limits::unlimited();
    limits.decoding_buffer_size = file_len.saturating_mul(4096).max(64 << 20);
    limits.ifd_value_size = file_len.saturating_add(1 << 20);
    limits.intermediate_buffer_size = file_len.saturating_add(1 << 20);
    let mut dec = Decoder::new(BufReader::new(file))
        .map_err(|e| fail(format!("not a readable TIFF file: {e}")))?
        .with_limits(limits);
    let (w, h) = dec
        .dimensions()
        .map_err(|e| fail(format!("cannot read the image size: {e}")))?;
    let (ncols, nrows) = (w as usize, h as usize);
    if ncols == 0 || nrows == 0 {
        return Err(fail(format!("empty image ({w}×{h} pixels)")));
    }
    match dec.colortype() {
        Ok(ColorType::Gray(_)) => {}
        Ok(other) => {
            return Err(fail(format!(
                "expected a single-band (grey) raster, found colour type {other:?}"
            )))
        }
        Err(e) => return Err(fail(format!("unsupported sample layout: {e}"))),
    }

    // --- georeferencing tags (read before the pixel data) ---
    let tag_f64s = |dec: &mut Decoder<BufReader<File>>, tag: Tag, what: &str| {
        dec.find_tag(tag)
            .map_err(|e| fail(format!("cannot read the {what}: {e}")))?
            .map(|v| {
                v.into_f64_vec()
                    .map_err(|e| fail(format!("the {what} is not a list of numbers: {e}")))
            })
            .transpose()
    };
    let scale = tag_f64s(
        &mut dec,
        Tag::ModelPixelScaleTag,
        "ModelPixelScaleTag (33550)",
    )?;
    let tie = tag_f64s(&mut dec, Tag::ModelTiepointTag, "ModelTiepointTag (33922)")?;
    let transform = tag_f64s(
        &mut dec,
        Tag::ModelTransformationTag,
        "ModelTransformationTag (34264)",
    )?;
    let keys: Vec<u16> = match dec
        .find_tag(Tag::GeoKeyDirectoryTag)
        .map_err(|e| fail(format!("cannot read the GeoKeyDirectory (34735): {e}")))?
    {
        Some(v) => v
            .into_u16_vec()
            .map_err(|e| fail(format!("the GeoKeyDirectory (34735) is not SHORTs: {e}")))?,
        None => Vec::new(),
    };
    let geokey = |id: u16| -> Option<u16> {
        // header: version, revision, minor, number of keys; then 4 SHORTs per key.
        let n = *keys.get(3)? as usize;
        keys.get(4..4 + 4 * n)?
            .chunks_exact(4)
            .find(|k| k[0] == id && k[1] == 0) // location 0: value is in the entry itself
            .map(|k| k[3])
    };
    let pixel_is_point = geokey(GT_RASTER_TYPE) == Some(2);
    let epsg = geokey(PROJECTED_CS_TYPE)
        .filter(|&c| c != 0 && c != USER_DEFINED)
        .or_else(|| geokey(GEOGRAPHIC_TYPE).filter(|&c| c != 0 && c != USER_DEFINED))
        .map(u32::from);
    let nodata: Option<f64> = match dec
        .find_tag(Tag::GdalNodata)
        .map_err(|e| fail(format!("cannot read the GDAL_NODATA tag (42113): {e}")))?
    {
        Some(v) => {
            let s = v
                .into_string()
                .map_err(|e| fail(format!("GDAL_NODATA tag (42113) is not ASCII: {e}")))?;
            let s = s.trim_matches(|c: char| c == '\0' || c.is_whitespace());
            if s.eq_ignore_ascii_case("nan") || s.is_empty() {
                None // NaN cells are NaN already
            } else {
                Some(s.parse::<f64>().map_err(|_| {
                    fail(format!(
                        "GDAL_NODATA tag (42113): expected a number, found '{s}'"
                    ))
                })?)
            }
        }
        None => None,
    };

    // (x of the western edge, y of the first stored row's edge, dx, signed dy)
    let (x_west, y_first, dx, sy) = match (&scale, &tie, &transform) {
        (Some(s), Some(t), _) => {
            if s.len() < 2 || t.len() < 6 {
                return Err(fail(format!(
                    "expected ModelPixelScaleTag with 3 values and ModelTiepointTag with 6, found {} and {}",
                    s.len(),
                    t.len()
                )));
            }
            let (i, j, x, y) = (t[0], t[1], t[3], t[4]);
            let (sx, sy) = (s[0], s[1]);
            // PixelIsPoint: raster coordinate (i, j) is the pixel centre; shift to the corner.
            let off = if pixel_is_point { 0.5 } else { 0.0 };
            (x - (i + off) * sx, y + (j + off) * sy, sx, sy)
        }
        (_, _, Some(m)) => {
            if m.len() < 16 {
                return Err(fail(format!(
                    "expected 16 values in ModelTransformationTag, found {}",
                    m.len()
                )));
            }
            // x = m0 i + m1 j + m3, y = m4 i + m5 j + m7
            if m[1] != 0.0 || m[4] != 0.0 {
                return Err(fail(
                    "the ModelTransformationTag rotates or shears the grid; only north-up grids are supported"
                        .into(),
                ));
            }
            let off = if pixel_is_point { 0.5 } else { 0.0 };
            let (sx, sy) = (m[0], -m[5]);
            (m[3] - off * sx, m[7] + off * sy, sx, sy)
        }
        _ => {
            return Err(fail(
                "no georeferencing: expected ModelTiepointTag (33922) and ModelPixelScaleTag \
                 (33550), or ModelTransformationTag (34264)"
                    .into(),
            ))
        }
    };
    if !(dx.is_finite() && dx > 0.0 && sy.is_finite() && sy != 0.0 && x_west.is_finite()) {
        return Err(fail(format!(
            "invalid georeferencing: pixel size {dx} × {sy}, west edge {x_west}"
        )));
    }

    // --- pixels ---
    let img = dec
        .read_image()
        .map_err(|e| fail(format!("cannot decode the image data: {e}")))?;
    let mut data = to_f64(img, nodata);
    if data.len() < ncols * nrows {
        return Err(fail(format!(
            "expected {} samples ({ncols}×{nrows}), decoded {}",
            ncols * nrows,
            data.len()
        )));
    }
    data.truncate(ncols * nrows);
    let (y_north, dy) = if sy > 0.0 {
        (y_first, sy)
    } else {
        // rows stored south to north: flip so that row 0 is north
        let dy = -sy;
        let flipped: Vec<f64> = data.chunks_exact(ncols).rev().flatten().copied().collect();
        data = flipped;
        (y_first + nrows as f64 * dy, dy)
    };
    Ok(Raster {
        source_name: name,
        ncols,
        nrows,
        x_west,
        y_north,
        dx,
        dy,
        data,
        crs: Crs { epsg, wkt: None },
    })
}

/// Convert decoded samples to f64, turning the NODATA value (rounded to the sample type) into
/// NaN.
fn to_f64(img: DecodingResult, nodata: Option<f64>) -> Vec<f64> {
    fn conv<T: Copy>(v: Vec<T>, nd: Option<f64>, f: impl Fn(T) -> f64) -> Vec<f64> {
        v.into_iter()
            .map(|s| {
                let z = f(s);
                if Some(z) == nd {
                    f64::NAN
                } else {
                    z
                }
            })
            .collect()
    }
    // NODATA in the sample type: integers only match integral sentinels.
    let int_nd = nodata.filter(|v| v.fract() == 0.0);
    match img {
        DecodingResult::F32(v) => conv(v, nodata.map(|x| x as f32 as f64), f64::from),
        DecodingResult::F64(v) => conv(v, nodata, |s| s),
        DecodingResult::F16(v) => conv(v, nodata.map(|x| x as f32 as f64), |s| {
            f64::from(f32::from(s))
        }),
        DecodingResult::I16(v) => conv(v, int_nd, f64::from),
        DecodingResult::U16(v) => conv(v, int_nd, f64::from),
        DecodingResult::I32(v) => conv(v, int_nd, f64::from),
        DecodingResult::U32(v) => conv(v, int_nd, f64::from),
        DecodingResult::I8(v) => conv(v, int_nd, f64::from),
        DecodingResult::U8(v) => conv(v, int_nd, f64::from),
        DecodingResult::I64(v) => conv(v, int_nd, |s| s as f64),
        DecodingResult::U64(v) => conv(v, int_nd, |s| s as f64),
    }
}
