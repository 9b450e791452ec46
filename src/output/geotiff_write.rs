//! Cell maps as GeoTIFF rasters (maximum depth, maximum speed, arrival time) for GIS.
//!
//! A [`MapGrid`] is a north-up grid of square pixels covering the mesh bounding box, its
//! edges snapped to multiples of the resolution (so maps of different runs align). Every
//! pixel centre is located in the mesh once ([`CellLocator`]); a pixel takes the value of the
//! cell containing its centre (piecewise-constant, exactly the finite-volume state), or
//! [`GEOTIFF_NODATA`] where the centre is outside the mesh or the value is not finite (e.g. an
//! arrival time of a cell that was never reached).
//!
//! Files are single-band float32, deflate-compressed, with the GeoTIFF tags
//! ModelPixelScale (33550), ModelTiepoint (33922, pixel (0, 0) corner → (x_west, y_north)),
//! GeoKeyDirectory (34735: GTModelType = projected, GTRasterType = PixelIsArea,
//! ProjectedCSType = the EPSG code when known) and GDAL_NODATA (42113) = "-9999". Written to
//! `<file>.tmp` and renamed.

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use tiff::encoder::colortype::Gray32Float;
use tiff::encoder::compression::DeflateLevel;
use tiff::encoder::{Compression, TiffEncoder};
use tiff::tags::Tag;

use super::{ensure_dir, write_atomic, MaxMaps, OutputContext, OutputError};
use crate::mesh::{CellLocator, Mesh};
use crate::raster::Crs;

/// NODATA value of the GeoTIFF maps (also in their GDAL_NODATA tag).
pub const GEOTIFF_NODATA: f32 = -9999.0;

/// Largest number of pixels of one map (keeps a float32 map below 2 GiB, a classic TIFF).
const MAX_PIXELS: usize = 1 << 29;

const OUTSIDE: u32 = u32::MAX;

/// A north-up pixel grid over a mesh and the cell under each pixel centre.
#[derive(Debug, Clone)]
pub struct MapGrid {
    /// x of the western edge of column 0 (m).
    pub x_west: f64,
    /// y of the northern edge of row 0 (m).
    pub y_north: f64,
    /// Pixel size (m), in x and y.
    pub resolution: f64,
    /// Columns (west → east).
    pub ncols: usize,
    /// Rows (north → south).
    pub nrows: usize,
    /// Cell under each pixel centre, row-major; `u32::MAX` outside the mesh.
    cell: Vec<u32>,
}

impl MapGrid {
    /// The grid of pixel size `resolution` covering the node bounding box of `mesh`.
    pub fn covering(
        mesh: &Mesh,
        locator: &CellLocator,
        resolution: f64,
    ) -> Result<Self, OutputError> {
        let bad = |msg: String| OutputError::Invalid {
            target: mesh.source_name.clone(),
            msg,
        };
        if !(resolution.is_finite() && resolution > 0.0) {
            return Err(bad(format!(
                "map resolution {resolution} m: expected a positive finite pixel size"
            )));
        }
        let [xmin, ymin, xmax, ymax] = mesh.bbox_world();
        let x_west = (xmin / resolution).floor() * resolution;
        let y_north = (ymax / resolution).ceil() * resolution;
        // 1e-9 pixel of slack so that an extent that is a whole number of pixels does not get
        // an extra column/row from rounding
        let count = |len: f64| ((len / resolution - 1e-9).ceil().max(1.0)) as usize;
        let ncols = count(xmax - x_west);
        let nrows = count(y_north - ymin);
        if ncols.saturating_mul(nrows) > MAX_PIXELS || ncols > u32::MAX as usize {
            return Err(bad(format!(
                "map resolution {resolution} m gives {ncols} × {nrows} pixels, more than {MAX_PIXELS}; choose a coarser resolution"
            )));
        }
        let mut cell = vec![OUTSIDE; ncols * nrows];
        cell.par_chunks_mut(ncols).enumerate().for_each(|(r, row)| {
            let y = y_north - (r as f64 + 0.5) * resolution;
            for (c, px) in row.iter_mut().enumerate() {
                let x = x_west + (c as f64 + 0.5) * resolution;
                if let Some(k) = locator.locate(mesh, x, y) {
                    *px = k as u32;
                }
            }
        });
        Ok(Self {
            x_west,
            y_north,
            resolution,
            ncols,
            nrows,
            cell,
        })
    }

    /// World coordinates of the centre of pixel (`row`, `col`).
    pub fn pixel_centre(&self, row: usize, col: usize) -> [f64; 2] {
        [
            self.x_west + (col as f64 + 0.5) * self.resolution,
            self.y_north - (row as f64 + 0.5) * self.resolution,
        ]
    }

    /// The cell under the centre of pixel (`row`, `col`), if any.
    pub fn cell_of_pixel(&self, row: usize, col: usize) -> Option<usize> {
        match self.cell[row * self.ncols + col] {
            OUTSIDE => None,
            k => Some(k as usize),
        }
    }

    /// Number of pixels whose centre is inside the mesh.
    pub fn n_inside(&self) -> usize {
        self.cell.iter().filter(|&&k| k != OUTSIDE).count()
    }

    /// Per-pixel float32 values of a cell field (row-major, [`GEOTIFF_NODATA`] outside the
    /// mesh or where the value is not finite).
    pub fn sample(&self, values: &[f64]) -> Vec<f32> {
        self.cell
            .iter()
            .map(|&k| match values.get(k as usize) {
                Some(v) if k != OUTSIDE && v.is_finite() => *v as f32,
                _ => GEOTIFF_NODATA,
            })
            .collect()
    }

    /// Write a cell field as a GeoTIFF at `path` (atomically).
    pub fn write_geotiff(&self, path: &Path, values: &[f64], crs: &Crs) -> Result<(), OutputError> {
        let data = self.sample(values);
        let mut keys: Vec<u16> = vec![
            1, 1, 0, 0, // version 1, revision 1.0, key count (filled below)
            1024, 0, 1, 1, // GTModelTypeGeoKey = ModelTypeProjected
            1025, 0, 1, 1, // GTRasterTypeGeoKey = RasterPixelIsArea
        ];
        if let Some(code) = crs.epsg.and_then(|e| u16::try_from(e).ok()) {
            keys.extend([3072, 0, 1, code]); // ProjectedCSTypeGeoKey
        }
        keys[3] = (keys.len() / 4 - 1) as u16;
        let r = self.resolution;
        let err = |e: tiff::TiffError| OutputError::Tiff {
            path: path.display().to_string(),
            msg: e.to_string(),
        };
        write_atomic(path, |w| {
            let mut enc = TiffEncoder::new(w)
                .map_err(err)?
                .with_compression(Compression::Deflate(DeflateLevel::Balanced));
            let mut img = enc
                .new_image::<Gray32Float>(self.ncols as u32, self.nrows as u32)
                .map_err(err)?;
            let d = img.encoder();
            d.write_tag(Tag::ModelPixelScaleTag, &[r, r, 0.0][..])
                .map_err(err)?;
            d.write_tag(
                Tag::ModelTiepointTag,
                &[0.0, 0.0, 0.0, self.x_west, self.y_north, 0.0][..],
            )
            .map_err(err)?;
            d.write_tag(Tag::GeoKeyDirectoryTag, &keys[..])
                .map_err(err)?;
            d.write_tag(Tag::GdalNodata, "-9999").map_err(err)?;
            img.write_data(&data).map_err(err)
        })
    }
}

/// Write `<dir>/<name>_max_depth.tif`, `_max_speed.tif` and `_arrival_time.tif` at pixel size
/// `resolution` (m). Returns the paths written.
pub fn write_map_geotiffs(
    ctx: &OutputContext,
    maps: &MaxMaps,
    resolution: f64,
) -> Result<Vec<PathBuf>, OutputError> {
    let n = ctx.mesh.n_cells();
    ensure_dir(ctx.dir)?;
    let locator = CellLocator::new(ctx.mesh);
    let grid = MapGrid::covering(ctx.mesh, &locator, resolution)?;
    let mut written = Vec::with_capacity(3);
    for (what, values) in [
        ("max_depth", &maps.max_depth),
        ("max_speed", &maps.max_speed),
        ("arrival_time", &maps.arrival_time),
    ] {
        let path = ctx.dir.join(format!("{}_{what}.tif", ctx.name));
        if values.len() != n {
            return Err(OutputError::Shape {
                target: path.display().to_string(),
                what: what.into(),
                expected: n,
                got: values.len(),
            });
        }
        grid.write_geotiff(&path, values, ctx.crs)?;
        written.push(path);
    }
    Ok(written)
}
