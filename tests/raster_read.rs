//! Raster reading and sampling: real DEMs (Colima GeoTIFF and ASCII grid, Merewether ASCII grid
//! with a `.prj`), synthetic ESRI grids, GeoTIFFs (strips and tiles, deflate/LZW/predictors)
//! and NetCDF grids written by the tests into a temporary folder.
//!
//! Reference numbers for the Colima GeoTIFF come from its SOURCE.md and from an independent
//! reading of the uncompressed float32 strips with Python/numpy (struct + frombuffer).

use std::path::{Path, PathBuf};

use lahar::data::shared_data;
use lahar::raster::{crs_disagreement, Crs, Raster, RasterError};

/// A fresh, unique temporary folder for one test; removed when dropped.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> TempDir {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        let dir =
            std::env::temp_dir().join(format!("lahar_raster_{tag}_{}_{nanos}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }
    fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Deterministic pseudo-random numbers in [0, 1) (64-bit LCG, top 53 bits).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Column and row of the highest cell.
fn argmax(r: &Raster) -> (usize, usize) {
    let mut best = (0, f64::NEG_INFINITY);
    for (k, &v) in r.data.iter().enumerate() {
        if v > best.1 {
            best = (k, v);
        }
    }
    (best.0 % r.ncols, best.0 / r.ncols)
}

fn format_err(r: Result<Raster, RasterError>) -> String {
    match r {
        Err(e @ RasterError::Format { .. }) => e.to_string(),
        Err(e) => panic!("expected a format error, got {e}"),
        Ok(_) => panic!("expected an error, the file was accepted"),
    }
}

// ---------------------------------------------------------------- real data

#[test]
#[cfg_attr(not(shared_data), ignore = "needs ../shared/data (set LAHAR_DATA)")]
fn colima_geotiff() {
    let path = shared_data("colima_dem/colimafinemini_5m_utm13n.tif");
    let r = Raster::read(&path).unwrap();
    assert_eq!((r.ncols, r.nrows), (900, 900));
    assert_eq!((r.dx, r.dy), (5.0, 5.0));
    assert_eq!((r.x_west, r.y_north), (641500.0, 2159000.0));
    assert_eq!(r.extent(), [641500.0, 2154500.0, 646000.0, 2159000.0]);
    assert_eq!(r.crs.epsg, Some(32613));
    assert_eq!(r.nodata_count(), 0);
    let (lo, hi) = r.min_max().unwrap();
    assert!((lo - 1807.7).abs() < 0.05, "min {lo}");
    assert!((hi - 3870.9).abs() < 0.05, "max {hi}");
    // Highest cell: column 734, row 193, centre E 645172.5 N 2158032.5 (SOURCE.md: about
    // E 645172, N 2158032).
    let (hc, hr) = argmax(&r);
    let [x, y] = r.cell_center(hc, hr);
    assert_eq!((hc, hr), (734, 193));
    assert!(
        (x - 645172.0).abs() <= 5.0 && (y - 2158032.0).abs() <= 5.0,
        "highest cell at ({x}, {y})"
    );
    // Values cross-checked with an independent numpy reading of the strips (float32, exact).
    for (c, row, v) in [
        (0, 0, 2510.679931640625),
        (899, 899, 2225.56005859375),
        (100, 200, 2645.3798828125),
        (123, 777, 2195.449951171875),
    ] {
        assert_eq!(r.value(c, row), v, "cell ({c}, {row})");
    }
    // Bilinear at the centre of cell (100, 200) = (642002.5, 2157997.5) is that cell exactly.
    let [x, y] = r.cell_center(100, 200);
    assert_eq!([x, y], [642002.5, 2157997.5]);
    assert_eq!(r.bilinear(x, y).unwrap(), 2645.3798828125);
    // Midway between the centres of cells (450..=451, 450..=451): the corner point
    // (643755, 2156745); cell values 2751.6201171875, 2753.3701171875, 2749.9599609375,
    // 2751.719970703125, mean 2751.66754150390625. Tolerance 1e-9 (f64 rounding).
    let z = r.bilinear(643755.0, 2156745.0).unwrap();
    let mean = (2751.6201171875 + 2753.3701171875 + 2749.9599609375 + 2751.719970703125) / 4.0;
    println!(
        "Colima 5 m: min {lo}, max {hi}, highest cell ({hc}, {hr}); corner sample {z} vs mean {mean} (diff {:.1e})",
        (z - mean).abs()
    );
    assert!((z - mean).abs() < 1e-9, "{z} vs {mean}");
    // Outside by a millimetre.
    assert!(matches!(
        r.bilinear(641499.999, 2156000.0),
        Err(RasterError::Outside { .. })
    ));
}

#[test]
#[cfg_attr(not(shared_data), ignore = "needs ../shared/data (set LAHAR_DATA)")]
fn colima_60m_ascii_grid() {
    let path = shared_data("colima_dem/colima_60m.asc");
    let r = Raster::read(&path).unwrap();
    assert_eq!((r.ncols, r.nrows), (450, 400));
    assert_eq!((r.dx, r.dy), (60.0, 60.0));
    assert_eq!(r.x_west, 637350.0);
    assert_eq!(r.y_north, 2145770.0 + 400.0 * 60.0);
    assert_eq!(r.extent()[1], 2145770.0);
    assert_eq!(r.nodata_count(), 0);
    assert!(
        r.data.iter().all(|v| v.fract() == 0.0),
        "values are whole metres"
    );
    assert_eq!(r.min_max(), Some((676.0, 4219.0)));
    // no .prj beside it: CRS unknown
    assert!(r.crs.is_unknown());
    let (c, row) = argmax(&r);
    let [x, y] = r.cell_center(c, row);
    assert!(
        (x - 645960.0).abs() <= 60.0 && (y - 2163500.0).abs() <= 60.0,
        "highest cell at ({x}, {y})"
    );
    // first cell of the file (north-west corner) is 1990
    assert_eq!(r.value(0, 0), 1990.0);
}

#[test]
#[cfg_attr(not(shared_data), ignore = "needs ../shared/data (set LAHAR_DATA)")]
fn merewether_ascii_grid_with_prj() {
    let path = shared_data("merewether_urban_flood/topography1.asc");
    let r = Raster::read(&path).unwrap();
    assert_eq!((r.ncols, r.nrows), (321, 416));
    assert_eq!(r.dx, 0.99993681000029);
    assert_eq!(r.x_west, 382249.79174463);
    assert_eq!(r.nodata_count(), 73);
    let (lo, hi) = r.min_max().unwrap();
    assert!(
        (lo - 16.47).abs() < 0.01 && (hi - 51.97).abs() < 0.01,
        "{lo}..{hi}"
    );
    assert_eq!(r.crs.epsg, Some(32756));
    assert!(r.crs.wkt.as_deref().unwrap().contains("Zone          56"));
    // Cell (0, 0) is NODATA (the file starts with -9999), cell (1, 0) is 42.9475.
    assert!(r.value(0, 0).is_nan());
    assert_eq!(r.value(1, 0), 42.9475);
    // Halfway between the centres of (0, 0) and (1, 0): touches the NODATA cell.
    let [x0, y0] = r.cell_center(0, 0);
    match r.bilinear(x0 + 0.5 * r.dx, y0) {
        Err(RasterError::NoData { col: 0, row: 0, .. }) => {}
        other => panic!("expected NoData at (0, 0), got {other:?}"),
    }
    // At the centre of (1, 0) only that cell is used.
    let [x1, y1] = r.cell_center(1, 0);
    assert_eq!(r.bilinear(x1, y1).unwrap(), 42.9475);
    let [xmin, ymin, xmax, ymax] = r.extent();
    for (x, y) in [
        (xmin - 0.01, 0.5 * (ymin + ymax)),
        (xmax + 0.01, 0.5 * (ymin + ymax)),
        (0.5 * (xmin + xmax), ymin - 0.01),
        (0.5 * (xmin + xmax), ymax + 0.01),
    ] {
        assert!(
            matches!(r.bilinear(x, y), Err(RasterError::Outside { .. })),
            "({x}, {y})"
        );
    }
    // Two real CRS that differ give a warning.
    let colima = Crs {
        epsg: Some(32613),
        wkt: None,
    };
    let w = crs_disagreement(&r.crs, &colima).unwrap();
    assert!(w.contains("32756") && w.contains("32613"), "{w}");
    assert_eq!(crs_disagreement(&r.crs, &r.crs.clone()), None);
}

// ---------------------------------------------------------------- synthetic ESRI grids

const A: f64 = 3.0;
const B: f64 = 0.02;
const C: f64 = -0.015;
fn linear(x: f64, y: f64) -> f64 {
    A + B * x + C * y
}

/// A 40 × 30 grid, cell 2.5, xllcorner 100, yllcorner 200, z = 3 + 0.02 x − 0.015 y at the
/// cell centres; CRLF line endings, rows wrapped over two lines, lower-case keys.
fn write_linear_asc(path: &Path) {
    let (ncols, nrows, x0, y0, h) = (40, 30, 100.0, 200.0, 2.5);
    let mut s = format!(
        "ncols {ncols}\r\nnrows {nrows}\r\nxllcorner {x0}\r\nyllcorner {y0}\r\ncellsize {h}\r\nnodata_value -9999\r\n"
    );
    for row in 0..nrows {
        let vals: Vec<String> = (0..ncols)
            .map(|col| {
                let x = x0 + (col as f64 + 0.5) * h;
                let y = y0 + (nrows as f64 - row as f64 - 0.5) * h;
                format!("{}", linear(x, y))
            })
            .collect();
        s.push_str(&vals[..20].join(" "));
        s.push_str("\r\n");
        s.push_str(&vals[20..].join(" "));
        s.push_str("\r\n");
    }
    std::fs::write(path, s).unwrap();
}

#[test]
fn linear_field_is_reproduced() {
    let dir = TempDir::new("linear");
    let path = dir.path("linear.asc");
    write_linear_asc(&path);
    std::fs::write(
        dir.path("linear.prj"),
        r#"PROJCS["WGS_1984_UTM_Zone_13N",GEOGCS["GCS_WGS_1984",DATUM["D_WGS_1984",SPHEROID["WGS_1984",6378137.0,298.257223563]]],PROJECTION["Transverse_Mercator"],UNIT["Meter",1.0]]"#,
    )
    .unwrap();
    let r = Raster::read(&path).unwrap();
    assert_eq!((r.ncols, r.nrows), (40, 30));
    assert_eq!(r.extent(), [100.0, 200.0, 200.0, 275.0]);
    assert_eq!(r.crs.epsg, Some(32613));
    assert!(r.crs.wkt.as_deref().unwrap().starts_with("PROJCS["));
    // Interior = between the outermost cell centres: x ∈ [101.25, 198.75], y ∈ [201.25, 273.75].
    let (xa, xb, ya, yb) = (101.25, 198.75, 201.25, 273.75);
    let mut rng = Lcg(12345);
    let mut worst: f64 = 0.0;
    for _ in 0..1000 {
        let x = xa + (xb - xa) * rng.next();
        let y = ya + (yb - ya) * rng.next();
        let z = r.bilinear(x, y).unwrap();
        worst = worst.max((z - linear(x, y)).abs());
    }
    println!("linear field: worst bilinear error {worst:.3e} over 1000 points");
    assert!(worst < 1e-12, "bilinear error {worst:e}");
    // triangle_average = value at the centroid, for random triangles in the interior.
    let mut worst_tri: f64 = 0.0;
    for _ in 0..1000 {
        let p = || [0.0; 2];
        let mut tri = [p(), p(), p()];
        for v in &mut tri {
            *v = [xa + (xb - xa) * rng.next(), ya + (yb - ya) * rng.next()];
        }
        let cx = (tri[0][0] + tri[1][0] + tri[2][0]) / 3.0;
        let cy = (tri[0][1] + tri[1][1] + tri[2][1]) / 3.0;
        let z = r.triangle_average(tri).unwrap();
        worst_tri = worst_tri.max((z - linear(cx, cy)).abs());
    }
    println!("linear field: worst triangle_average error {worst_tri:.3e} over 1000 triangles");
    assert!(worst_tri < 1e-12, "triangle_average error {worst_tri:e}");
    // In the edge strip the value is clamped to the edge cells: at the west edge x = 100 the
    // value is that of the first column's centre line x = 101.25.
    let z = r.bilinear(100.0, 240.0).unwrap();
    assert!((z - linear(101.25, 240.0)).abs() < 1e-12, "{z}");
    // A triangle with a corner outside fails only if a midpoint is outside.
    assert!(matches!(
        r.triangle_average([[90.0, 240.0], [91.0, 240.0], [90.0, 241.0]]),
        Err(RasterError::Outside { .. })
    ));
}

#[test]
fn malformed_ascii_grids_name_file_and_line() {
    let dir = TempDir::new("malformed");
    let header = "ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n";

    let bad_header = dir.path("bad_header.asc");
    std::fs::write(&bad_header, "ncols three\nnrows 2\n").unwrap();
    let e = format_err(Raster::read(&bad_header));
    assert!(e.contains("bad_header.asc"), "{e}");
    assert!(e.contains("line 1") && e.contains("'three'"), "{e}");

    let unknown_key = dir.path("unknown_key.asc");
    std::fs::write(
        &unknown_key,
        "ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncelsize 1\n1 2 3\n",
    )
    .unwrap();
    let e = format_err(Raster::read(&unknown_key));
    assert!(
        e.contains("unknown_key.asc: line 5: unknown header key 'celsize'"),
        "{e}"
    );

    let few = dir.path("too_few.asc");
    std::fs::write(&few, format!("{header}1 2 3\n4 5\n")).unwrap();
    let e = format_err(Raster::read(&few));
    assert!(e.contains("too_few.asc"), "{e}");
    assert!(
        e.contains("line 7: expected 3 values per row, found 2"),
        "{e}"
    );

    let truncated = dir.path("truncated.asc");
    std::fs::write(&truncated, format!("{header}1 2 3\n")).unwrap();
    let e = format_err(Raster::read(&truncated));
    assert!(
        e.contains("truncated.asc") && e.contains("expected 6 values") && e.contains("found 3"),
        "{e}"
    );

    let nonnum = dir.path("non_numeric.asc");
    std::fs::write(&nonnum, format!("{header}1 2 3\n4 abc 6\n")).unwrap();
    let e = format_err(Raster::read(&nonnum));
    assert!(e.contains("non_numeric.asc"), "{e}");
    assert!(
        e.contains("expected a number, found 'abc' at line 7"),
        "{e}"
    );

    let missing = dir.path("does_not_exist.asc");
    let e = format_err(Raster::read(&missing));
    assert!(
        e.contains("does_not_exist.asc") && e.contains("cannot read"),
        "{e}"
    );

    let ext = dir.path("grid.xyz");
    std::fs::write(&ext, "1 2 3\n").unwrap();
    let e = format_err(Raster::read(&ext));
    assert!(
        e.contains("grid.xyz") && e.contains("unknown raster file extension"),
        "{e}"
    );
}

// ---------------------------------------------------------------- GeoTIFF

mod tif {
    use std::io::Cursor;
    use std::path::Path;

    use tiff::encoder::compression::{CompressionAlgorithm, Deflate, Lzw};
    use tiff::encoder::{colortype, Compression, TiffEncoder};
    use tiff::tags::{Predictor, Tag};

    pub const NX: usize = 37;
    pub const NY: usize = 23;

    /// GeoKeyDirectory: model type, raster type (1 area, 2 point), and a CRS key.
    pub fn geokeys(raster_type: u16, crs_key: u16, code: u16) -> Vec<u16> {
        let model = if crs_key == 3072 { 1 } else { 2 };
        vec![
            1,
            1,
            0,
            3, //
            1024,
            0,
            1,
            model, //
            1025,
            0,
            1,
            raster_type, //
            crs_key,
            0,
            1,
            code,
        ]
    }

    pub fn field(col: usize, row: usize) -> f32 {
        1000.0 + 1.5 * col as f32 - 0.75 * row as f32 + 0.125 * ((col * row) % 7) as f32
    }

    /// Tiled float32 GeoTIFF, 16×16 tiles (edge tiles padded), compression 8 (deflate) or
    /// 5 (LZW), predictor 1 (none) or 3 (floating point), written with the tiff crate's
    /// directory encoder and its compressors.
    #[allow(clippy::too_many_arguments)]
    pub fn write_tiled_f32(
        path: &Path,
        data: &[f32],
        lzw: bool,
        fp_predictor: bool,
        scale: [f64; 3],
        tie: [f64; 6],
        keys: &[u16],
        nodata: Option<&str>,
    ) {
        const T: usize = 16;
        let (tx, ty) = (NX.div_ceil(T), NY.div_ceil(T));
        let mut buf = Cursor::new(Vec::new());
        {
            let mut enc = TiffEncoder::new(&mut buf).unwrap();
            let mut dir = enc.image_directory().unwrap();
            let mut offsets = Vec::new();
            let mut counts = Vec::new();
            for tr in 0..ty {
                for tc in 0..tx {
                    // the tile's samples, padded with zeros
                    let mut tile = vec![0f32; T * T];
                    for r in 0..T {
                        for c in 0..T {
                            let (gr, gc) = (tr * T + r, tc * T + c);
                            if gr < NY && gc < NX {
                                tile[r * T + c] = data[gr * NX + gc];
                            }
                        }
                    }
                    let mut bytes = Vec::with_capacity(4 * T * T);
                    if fp_predictor {
                        // TIFF Technical Note 3: per row, big-endian bytes shuffled by
                        // significance, then byte-wise horizontal differencing.
                        for row in tile.chunks_exact(T) {
                            let mut sh = vec![0u8; 4 * T];
                            for (i, v) in row.iter().enumerate() {
                                for (k, b) in v.to_be_bytes().iter().enumerate() {
                                    sh[k * T + i] = *b;
                                }
                            }
                            for i in (1..sh.len()).rev() {
                                sh[i] = sh[i].wrapping_sub(sh[i - 1]);
                            }
                            bytes.extend_from_slice(&sh);
                        }
                    } else {
                        for v in &tile {
                            bytes.extend_from_slice(&v.to_ne_bytes());
                        }
                    }
                    let mut packed = Vec::new();
                    if lzw {
                        Lzw.write_to(&mut packed, &bytes).unwrap();
                    } else {
                        Deflate::default().write_to(&mut packed, &bytes).unwrap();
                    }
                    offsets.push(dir.write_data(&packed[..]).unwrap() as u32);
                    counts.push(packed.len() as u32);
                }
            }
            dir.write_tag(Tag::ImageWidth, NX as u32).unwrap();
            dir.write_tag(Tag::ImageLength, NY as u32).unwrap();
            dir.write_tag(Tag::BitsPerSample, 32u16).unwrap();
            dir.write_tag(Tag::Compression, if lzw { 5u16 } else { 8u16 })
                .unwrap();
            dir.write_tag(Tag::PhotometricInterpretation, 1u16).unwrap();
            dir.write_tag(Tag::SamplesPerPixel, 1u16).unwrap();
            dir.write_tag(Tag::PlanarConfiguration, 1u16).unwrap();
            dir.write_tag(Tag::Predictor, if fp_predictor { 3u16 } else { 1u16 })
                .unwrap();
            dir.write_tag(Tag::SampleFormat, 3u16).unwrap();
            dir.write_tag(Tag::TileWidth, T as u32).unwrap();
            dir.write_tag(Tag::TileLength, T as u32).unwrap();
            dir.write_tag(Tag::TileOffsets, &offsets[..]).unwrap();
            dir.write_tag(Tag::TileByteCounts, &counts[..]).unwrap();
            dir.write_tag(Tag::ModelPixelScaleTag, &scale[..]).unwrap();
            dir.write_tag(Tag::ModelTiepointTag, &tie[..]).unwrap();
            dir.write_tag(Tag::GeoKeyDirectoryTag, keys).unwrap();
            if let Some(nd) = nodata {
                dir.write_tag(Tag::GdalNodata, nd).unwrap();
            }
            dir.finish().unwrap();
        }
        std::fs::write(path, buf.into_inner()).unwrap();
    }

    /// Strip-organised int16 GeoTIFF, deflate with horizontal predictor, via the high-level
    /// image encoder.
    pub fn write_strips_i16(
        path: &Path,
        data: &[i16],
        scale: [f64; 3],
        tie: [f64; 6],
        keys: &[u16],
        nodata: &str,
    ) {
        let mut buf = Cursor::new(Vec::new());
        {
            let mut enc = TiffEncoder::new(&mut buf)
                .unwrap()
                .with_compression(Compression::Deflate(Default::default()))
                .with_predictor(Predictor::Horizontal);
            let mut img = enc
                .new_image::<colortype::GrayI16>(NX as u32, NY as u32)
                .unwrap();
            img.rows_per_strip(5).unwrap();
            let d = img.encoder();
            d.write_tag(Tag::ModelPixelScaleTag, &scale[..]).unwrap();
            d.write_tag(Tag::ModelTiepointTag, &tie[..]).unwrap();
            d.write_tag(Tag::GeoKeyDirectoryTag, keys).unwrap();
            d.write_tag(Tag::GdalNodata, nodata).unwrap();
            img.write_data(data).unwrap();
        }
        std::fs::write(path, buf.into_inner()).unwrap();
    }

    /// Strip-organised float64 GeoTIFF, LZW, no predictor, with a negative y scale (rows stored
    /// south to north).
    pub fn write_strips_f64_south_up(
        path: &Path,
        data: &[f64],
        scale: [f64; 3],
        tie: [f64; 6],
        keys: &[u16],
    ) {
        let mut buf = Cursor::new(Vec::new());
        {
            let mut enc = TiffEncoder::new(&mut buf)
                .unwrap()
                .with_compression(Compression::Lzw);
            let mut img = enc
                .new_image::<colortype::Gray64Float>(NX as u32, NY as u32)
                .unwrap();
            let d = img.encoder();
            d.write_tag(Tag::ModelPixelScaleTag, &scale[..]).unwrap();
            d.write_tag(Tag::ModelTiepointTag, &tie[..]).unwrap();
            d.write_tag(Tag::GeoKeyDirectoryTag, keys).unwrap();
            img.write_data(data).unwrap();
        }
        std::fs::write(path, buf.into_inner()).unwrap();
    }
}

#[test]
fn tiled_deflate_geotiff_pixel_is_area() {
    let dir = TempDir::new("tif_deflate");
    let path = dir.path("tiled_deflate.tif");
    let mut data: Vec<f32> = (0..tif::NX * tif::NY)
        .map(|k| tif::field(k % tif::NX, k / tif::NX))
        .collect();
    data[5 * tif::NX + 7] = -9999.0; // NODATA at column 7, row 5
    tif::write_tiled_f32(
        &path,
        &data,
        false,
        false,
        [10.0, 10.0, 0.0],
        [0.0, 0.0, 0.0, 500000.0, 4000000.0, 0.0],
        &tif::geokeys(1, 3072, 32613),
        Some("-9999"),
    );
    let r = Raster::read(&path).unwrap();
    assert_eq!((r.ncols, r.nrows), (tif::NX, tif::NY));
    assert_eq!(
        (r.x_west, r.y_north, r.dx, r.dy),
        (500000.0, 4000000.0, 10.0, 10.0)
    );
    assert_eq!(r.crs.epsg, Some(32613));
    assert_eq!(r.nodata_count(), 1);
    assert!(r.value(7, 5).is_nan());
    for row in 0..tif::NY {
        for col in 0..tif::NX {
            if (col, row) != (7, 5) {
                assert_eq!(
                    r.value(col, row),
                    tif::field(col, row) as f64,
                    "({col}, {row})"
                );
            }
        }
    }
    let [x, y] = r.cell_center(7, 5);
    assert!(matches!(
        r.bilinear(x + 2.0, y - 3.0),
        Err(RasterError::NoData { col: 7, row: 5, .. })
    ));
}

#[test]
fn tiled_lzw_float_predictor_geotiff_pixel_is_point() {
    let dir = TempDir::new("tif_lzw");
    let path = dir.path("tiled_lzw_fp.tiff");
    let data: Vec<f32> = (0..tif::NX * tif::NY)
        .map(|k| tif::field(k % tif::NX, k / tif::NX))
        .collect();
    // Geographic grid, PixelIsPoint: the tie point (lon 10, lat 47) is the centre of pixel
    // (0, 0), so the west edge is 10 − 0.005 and the north edge 47 + 0.005.
    tif::write_tiled_f32(
        &path,
        &data,
        true,
        true,
        [0.01, 0.01, 0.0],
        [0.0, 0.0, 0.0, 10.0, 47.0, 0.0],
        &tif::geokeys(2, 2048, 4326),
        None,
    );
    let r = Raster::read(&path).unwrap();
    assert_eq!(r.crs.epsg, Some(4326));
    assert!((r.x_west - 9.995).abs() < 1e-12 && (r.y_north - 47.005).abs() < 1e-12);
    let [x, y] = r.cell_center(0, 0);
    assert!((x - 10.0).abs() < 1e-12 && (y - 47.0).abs() < 1e-12);
    assert_eq!(r.nodata_count(), 0);
    for row in 0..tif::NY {
        for col in 0..tif::NX {
            assert_eq!(
                r.value(col, row),
                tif::field(col, row) as f64,
                "({col}, {row})"
            );
        }
    }
}

#[test]
fn strip_int16_and_float64_geotiffs() {
    let dir = TempDir::new("tif_strips");
    // int16, deflate + horizontal predictor, GDAL_NODATA -32768 at column 36, row 22.
    let path = dir.path("strips_i16.tif");
    let mut data: Vec<i16> = (0..tif::NX * tif::NY)
        .map(|k| 1200 + (k % tif::NX) as i16 * 3 - (k / tif::NX) as i16 * 2)
        .collect();
    let last = data.len() - 1;
    data[last] = -32768;
    tif::write_strips_i16(
        &path,
        &data,
        [2.0, 2.0, 0.0],
        [0.0, 0.0, 0.0, 1000.0, 2000.0, 0.0],
        &tif::geokeys(1, 3072, 32756),
        "-32768",
    );
    let r = Raster::read(&path).unwrap();
    assert_eq!(r.crs.epsg, Some(32756));
    assert_eq!(r.extent(), [1000.0, 2000.0 - 46.0, 1074.0, 2000.0]);
    assert_eq!(r.nodata_count(), 1);
    assert!(r.value(36, 22).is_nan());
    assert_eq!(r.value(0, 0), 1200.0);
    assert_eq!(r.value(36, 0), 1200.0 + 108.0);
    assert_eq!(r.value(0, 22), 1200.0 - 44.0);

    // float64, LZW, stored south to north (negative y scale, tie point at the south-west
    // corner): row 0 of the file is the southern row and must come out as the last row.
    let path = dir.path("strips_f64.tif");
    let data: Vec<f64> = (0..tif::NX * tif::NY)
        .map(|k| (k % tif::NX) as f64 + 0.001 * (k / tif::NX) as f64)
        .collect();
    tif::write_strips_f64_south_up(
        &path,
        &data,
        [1.0, -1.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        &tif::geokeys(1, 3072, 32613),
    );
    let r = Raster::read(&path).unwrap();
    assert_eq!(r.extent(), [0.0, 0.0, tif::NX as f64, tif::NY as f64]);
    assert_eq!(r.value(3, tif::NY - 1), 3.0); // file row 0
    assert_eq!(r.value(3, 0), 3.0 + 0.001 * (tif::NY - 1) as f64); // file row NY-1
}

#[test]
fn bad_geotiffs_are_errors() {
    let dir = TempDir::new("tif_bad");
    let path = dir.path("not_a_tiff.tif");
    std::fs::write(&path, b"this is not a TIFF").unwrap();
    let e = format_err(Raster::read(&path));
    assert!(e.contains("not_a_tiff.tif") && e.contains("TIFF"), "{e}");
    let e = format_err(Raster::read(&dir.path("missing.tif")));
    assert!(
        e.contains("missing.tif") && e.contains("cannot open"),
        "{e}"
    );
    // A plain TIFF without georeferencing tags.
    let path = dir.path("plain.tif");
    let mut buf = std::io::Cursor::new(Vec::new());
    tiff::encoder::TiffEncoder::new(&mut buf)
        .unwrap()
        .write_image::<tiff::encoder::colortype::Gray32Float>(2, 2, &[1.0, 2.0, 3.0, 4.0])
        .unwrap();
    std::fs::write(&path, buf.into_inner()).unwrap();
    let e = format_err(Raster::read(&path));
    assert!(
        e.contains("plain.tif") && e.contains("no georeferencing"),
        "{e}"
    );
}

// ---------------------------------------------------------------- NetCDF

/// CF-style grid: dimensions (y, x), y ascending (south first), x descending, a `time` variable
/// first (not a grid), float32 `elevation` with `_FillValue` −9999 and a `grid_mapping` variable
/// with `crs_wkt` and `epsg_code`; plus a packed int16 variable `depth` with scale/offset.
fn write_netcdf(path: &Path, ys: &[f64], xs: &[f64]) -> Result<(), netcdf::Error> {
    let (ny, nx) = (ys.len(), xs.len());
    let mut f = netcdf::create(path)?;
    f.add_dimension("time", 1)?;
    f.add_dimension("y", ny)?;
    f.add_dimension("x", nx)?;
    let mut t = f.add_variable::<f64>("time", &["time"])?;
    t.put_values(&[0.0], ..)?;
    let mut xv = f.add_variable::<f64>("x", &["x"])?;
    xv.put_attribute("standard_name", "projection_x_coordinate")?;
    xv.put_values(xs, ..)?;
    let mut yv = f.add_variable::<f64>("y", &["y"])?;
    yv.put_attribute("standard_name", "projection_y_coordinate")?;
    yv.put_values(ys, ..)?;
    let mut crs = f.add_variable::<i32>("crs", &[])?;
    crs.put_attribute(
        "crs_wkt",
        r#"PROJCS["WGS 84 / UTM zone 13N",GEOGCS["WGS 84"],AUTHORITY["EPSG","32613"]]"#,
    )?;
    crs.put_attribute("epsg_code", "EPSG:32613")?;
    let mut z = f.add_variable::<f32>("elevation", &["y", "x"])?;
    z.set_fill_value(-9999.0f32)?;
    z.put_attribute("grid_mapping", "crs")?;
    let mut vals = Vec::with_capacity(nx * ny);
    for (iy, &y) in ys.iter().enumerate() {
        for (ix, &x) in xs.iter().enumerate() {
            vals.push(if (ix, iy) == (1, 0) {
                -9999.0f32
            } else {
                (linear(x, y) * 100.0).round() as f32 / 100.0
            });
        }
    }
    z.put_values(&vals, ..)?;
    let mut d = f.add_variable::<i16>("depth", &["y", "x"])?;
    d.put_attribute("scale_factor", 0.5f64)?;
    d.put_attribute("add_offset", 10.0f64)?;
    d.put_attribute("missing_value", -1i16)?;
    let dv: Vec<i16> = (0..nx * ny)
        .map(|k| if k == 3 { -1 } else { k as i16 })
        .collect();
    d.put_values(&dv, ..)?;
    f.close()
}

#[test]
fn netcdf_grid_orientation_fill_and_crs() {
    let dir = TempDir::new("netcdf");
    let path = dir.path("grid.nc");
    let ys = [205.0, 215.0, 225.0]; // ascending: south first
    let xs = [140.0, 130.0, 120.0, 110.0]; // descending: east first
    write_netcdf(&path, &ys, &xs).unwrap();
    let r = Raster::read(&path).unwrap();
    assert_eq!((r.ncols, r.nrows), (4, 3));
    assert_eq!(r.extent(), [105.0, 200.0, 145.0, 230.0]);
    assert_eq!(r.crs.epsg, Some(32613));
    assert!(r.crs.wkt.as_deref().unwrap().contains("UTM zone 13N"));
    // file (ix = 1, iy = 0) = (x 130, y 205) is the fill value: column 2 (x 130), row 2 (south).
    assert_eq!(r.nodata_count(), 1);
    assert!(r.value(2, 2).is_nan());
    for row in 0..3 {
        for col in 0..4 {
            if (col, row) == (2, 2) {
                continue;
            }
            let [x, y] = r.cell_center(col, row);
            let expect = ((linear(x, y) * 100.0).round() as f32 / 100.0) as f64;
            assert_eq!(r.value(col, row), expect, "({col}, {row}) at ({x}, {y})");
        }
    }
    // The packed variable, by name: value = raw · 0.5 + 10; raw k = iy·4 + ix; k = 3 missing.
    let d = Raster::read_netcdf(&path, Some("depth")).unwrap();
    // k = 3 is (ix 3, iy 0) = (x 110, y 205) → column 0, row 2.
    assert!(d.value(0, 2).is_nan());
    assert_eq!(d.nodata_count(), 1);
    // (column 3 = x 140 = ix 0, row 0 = y 225 = iy 2) → k = 8 → 14.
    assert_eq!(d.value(3, 0), 14.0);
    // A variable that is not a grid, and one that does not exist.
    let e = format_err(Raster::read_netcdf(&path, Some("time")));
    assert!(e.contains("grid.nc") && e.contains("'time'"), "{e}");
    let e = format_err(Raster::read_netcdf(&path, Some("nope")));
    assert!(
        e.contains("no variable 'nope'") && e.contains("elevation"),
        "{e}"
    );
}

#[test]
fn netcdf_nonuniform_coordinates_are_an_error() {
    let dir = TempDir::new("netcdf_nonuniform");
    let path = dir.path("bad.nc");
    write_netcdf(&path, &[205.0, 215.0, 225.0], &[110.0, 120.0, 131.0, 140.0]).unwrap();
    let e = format_err(Raster::read(&path));
    assert!(
        e.contains("bad.nc") && e.contains("'x' is not uniformly spaced"),
        "{e}"
    );
    let e = format_err(Raster::read(&dir.path("absent.nc")));
    assert!(e.contains("absent.nc"), "{e}");
}
