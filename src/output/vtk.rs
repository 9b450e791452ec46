//! VTK XML UnstructuredGrid (`.vtu`) snapshots and their `.pvd` time collection, for ParaView.
//!
//! Each snapshot `k` (0-based) is `<dir>/<name>_<kkkk>.vtu`: the mesh nodes in **world**
//! coordinates as Float64 points (x, y, z = 0; UTM coordinates of 10⁶–10⁷ m would lose
//! centimetres in Float32), the triangles, cell data = every field of the snapshot plus `bed`,
//! and point data `bed_node` (the bed averaged to the nodes, weighted by cell area) so that
//! ParaView's "Warp By Scalar" gives a 3-D view. Binary data are zlib-compressed.
//! `<dir>/<name>.pvd` lists the snapshots with their times and is rewritten (atomically)
//! after every snapshot; it exists, empty, from the creation of the series. At
//! [`Observer::finish`], `<dir>/<name>_max.vtu` holds `max_depth`, `max_speed`,
//! `arrival_time` (−9999, the map fill value, where never reached) and `bed` (not listed in the `.pvd`).

use std::path::{Path, PathBuf};

use vtkio::model::{
    Attribute, Attributes, ByteOrder, CellType, Cells, DataArray, DataSet, UnstructuredGridPiece,
    Version, VertexNumbers, Vtk,
};
use vtkio::xml::Compressor;

use super::{
    check_context, check_time, check_values, ensure_dir, pvd::write_pvd, write_atomic, FieldMeta,
    MaxMaps, Observer, OutputContext, OutputError, Snapshot,
};

/// zlib level of the binary arrays (1 fastest … 9 smallest): snapshots are frequent and
/// float64 data compress little better at higher levels.
const ZLIB_LEVEL: u32 = 1;

/// A series of `.vtu` snapshots with a `.pvd` index.
#[derive(Debug)]
pub struct VtkSeries {
    dir: PathBuf,
    name: String,
    fields: Vec<FieldMeta>,
    n_cells: usize,
    /// x, y, z per node (world coordinates).
    points: Vec<f64>,
    connectivity: Vec<u64>,
    offsets: Vec<u64>,
    bed: Vec<f64>,
    bed_node: Vec<f64>,
    /// (time, file name relative to `dir`) of every snapshot written.
    entries: Vec<(f64, String)>,
}

impl VtkSeries {
    /// Prepare the series: create the folder and write an empty `<name>.pvd` (so an
    /// unwritable folder is reported now, not at the first snapshot).
    pub fn new(ctx: &OutputContext) -> Result<Self, OutputError> {
        Self::resume(ctx, &[])
    }

    /// Continue the series of a stopped run whose first `times.len()` snapshots (at `times`)
    /// are kept: their `.vtu` files must exist; later snapshots of the series are removed and
    /// the `.pvd` is rewritten to list exactly the kept ones. With no times this is
    /// [`VtkSeries::new`] (older snapshots of the same name are removed as well).
    pub fn resume(ctx: &OutputContext, times: &[f64]) -> Result<Self, OutputError> {
        let pvd = ctx.dir.join(format!("{}.pvd", ctx.name));
        check_context(ctx, &pvd, &["bed"])?;
        ensure_dir(ctx.dir)?;
        let mut series = Self::build(ctx);
        series.resume_entries(times)?;
        Ok(series)
    }

    /// The series' static data, without touching any file.
    fn build(ctx: &OutputContext) -> Self {
        let mesh = ctx.mesh;
        let mut points = Vec::with_capacity(3 * mesh.n_nodes());
        for &p in &mesh.nodes {
            let w = mesh.to_world(p);
            points.extend_from_slice(&[w[0], w[1], 0.0]);
        }
        let mut connectivity = Vec::with_capacity(3 * mesh.n_cells());
        for t in &mesh.triangles {
            connectivity.extend(t.iter().map(|&n| n as u64));
        }
        let offsets = (1..=mesh.n_cells() as u64).map(|k| 3 * k).collect();
        // bed at the nodes: area-weighted mean of the surrounding cells
        let mut sum = vec![0.0; mesh.n_nodes()];
        let mut weight = vec![0.0; mesh.n_nodes()];
        for (c, t) in mesh.triangles.iter().enumerate() {
            for &n in t {
                sum[n as usize] += mesh.cell_area[c] * ctx.bed[c];
                weight[n as usize] += mesh.cell_area[c];
            }
        }
        let bed_node = sum
            .iter()
            .zip(&weight)
            .map(|(s, w)| if *w > 0.0 { s / w } else { f64::NAN })
            .collect();
        Self {
            dir: ctx.dir.to_path_buf(),
            name: ctx.name.to_string(),
            fields: ctx.fields.to_vec(),
            n_cells: mesh.n_cells(),
            points,
            connectivity,
            offsets,
            bed: ctx.bed.to_vec(),
            bed_node,
            entries: Vec::new(),
        }
    }

    fn resume_entries(&mut self, times: &[f64]) -> Result<(), OutputError> {
        let series = self;
        for (k, &t) in times.iter().enumerate() {
            let file = series.snapshot_name(k);
            let path = series.dir.join(&file);
            if !path.is_file() {
                return Err(OutputError::invalid(
                    &path,
                    format!("snapshot {k} of the run being resumed is missing"),
                ));
            }
            series.entries.push((t, file));
        }
        series.remove_snapshots_from(times.len())?;
        write_pvd(&series.pvd_path(), &series.entries)
    }

    /// Write one stand-alone `<dir>/<file_name>` (not part of the series, not listed in the
    /// `.pvd`) with the given cell fields plus `bed`, e.g. a diagnostic snapshot.
    pub fn write_single(
        ctx: &OutputContext,
        file_name: &str,
        fields: &[(&str, &[f64])],
    ) -> Result<PathBuf, OutputError> {
        let path = ctx.dir.join(file_name);
        check_context(ctx, &path, &["bed"])?;
        ensure_dir(ctx.dir)?;
        let series = Self::build(ctx);
        let mut cell_fields: Vec<(String, Vec<f64>)> = Vec::with_capacity(fields.len() + 1);
        for (name, v) in fields {
            if v.len() != series.n_cells {
                return Err(OutputError::Shape {
                    target: path.display().to_string(),
                    what: format!("field `{name}`"),
                    expected: series.n_cells,
                    got: v.len(),
                });
            }
            cell_fields.push((name.to_string(), v.to_vec()));
        }
        cell_fields.push(("bed".into(), series.bed.clone()));
        series.write_vtu(&path, cell_fields)?;
        Ok(path)
    }

    /// File name of snapshot `k`.
    fn snapshot_name(&self, k: usize) -> String {
        format!("{}_{k:04}.vtu", self.name)
    }

    /// Remove the snapshot files `k ≥ first` of this series (and leftover `.tmp` files).
    fn remove_snapshots_from(&self, first: usize) -> Result<(), OutputError> {
        let prefix = format!("{}_", self.name);
        let Ok(rd) = std::fs::read_dir(&self.dir) else {
            return Ok(());
        };
        for e in rd.flatten() {
            let fname = e.file_name();
            let Some(f) = fname.to_str() else { continue };
            let Some(rest) = f.strip_prefix(&prefix) else {
                continue;
            };
            let num = rest
                .strip_suffix(".vtu")
                .or_else(|| rest.strip_suffix(".vtu.tmp"));
            let Some(num) = num else { continue };
            if num.len() >= 4 && num.bytes().all(|b| b.is_ascii_digit()) {
                let k: usize = num.parse().unwrap_or(usize::MAX);
                if k >= first || f.ends_with(".tmp") {
                    std::fs::remove_file(e.path()).map_err(|err| {
                        OutputError::io(&e.path(), "remove the later snapshot", err)
                    })?;
                }
            }
        }
        Ok(())
    }

    /// Number of snapshots written (or kept from a resumed run).
    pub fn n_snapshots(&self) -> usize {
        self.entries.len()
    }

    /// Path of the `.pvd` collection.
    pub fn pvd_path(&self) -> PathBuf {
        self.dir.join(format!("{}.pvd", self.name))
    }

    /// Paths of the `.vtu` snapshots written so far.
    pub fn snapshot_paths(&self) -> Vec<PathBuf> {
        self.entries.iter().map(|(_, f)| self.dir.join(f)).collect()
    }

    fn write_vtu(
        &self,
        path: &Path,
        cell_fields: Vec<(String, Vec<f64>)>,
    ) -> Result<(), OutputError> {
        let cell = cell_fields
            .into_iter()
            .map(|(name, v)| Attribute::DataArray(DataArray::scalars(name, 1).with_data(v)))
            .collect();
        let point = vec![Attribute::DataArray(
            DataArray::scalars("bed_node", 1).with_data(self.bed_node.clone()),
        )];
        let piece = UnstructuredGridPiece {
            points: self.points.clone().into(),
            cells: Cells {
                cell_verts: VertexNumbers::XML {
                    connectivity: self.connectivity.clone(),
                    offsets: self.offsets.clone(),
                },
                types: vec![CellType::Triangle; self.n_cells],
            },
            data: Attributes { point, cell },
        };
        let vtk = Vtk {
            version: Version::new_xml(1, 0),
            title: self.name.clone(),
            byte_order: ByteOrder::LittleEndian,
            data: DataSet::inline(piece),
            file_path: None,
        };
        let vtk_err = |e: &dyn std::fmt::Display| OutputError::Vtk {
            path: path.display().to_string(),
            msg: e.to_string(),
        };
        let xml = vtk
            .try_into_xml_format(Compressor::ZLib, ZLIB_LEVEL)
            .map_err(|e| vtk_err(&e))?;
        write_atomic(path, |w| xml.write(w).map_err(|e| vtk_err(&e)))
    }
}

impl Observer for VtkSeries {
    fn snapshot(&mut self, snap: &Snapshot) -> Result<(), OutputError> {
        let file = self.snapshot_name(self.entries.len());
        let path = self.dir.join(&file);
        check_values(snap.values, &self.fields, self.n_cells, &path)?;
        check_time(snap.time, &path)?;
        if let Some(&(previous, _)) = self.entries.last() {
            if snap.time <= previous {
                return Err(OutputError::TimeNotIncreasing {
                    target: path.display().to_string(),
                    time: snap.time,
                    previous,
                });
            }
        }
        let mut cell_fields: Vec<(String, Vec<f64>)> = self
            .fields
            .iter()
            .zip(snap.values)
            .map(|(f, v)| (f.name.to_string(), v.to_vec()))
            .collect();
        cell_fields.push(("bed".into(), self.bed.clone()));
        self.write_vtu(&path, cell_fields)?;
        self.entries.push((snap.time, file));
        write_pvd(&self.pvd_path(), &self.entries)
    }

    fn finish(&mut self, maps: &MaxMaps) -> Result<(), OutputError> {
        let path = self.dir.join(format!("{}_max.vtu", self.name));
        for (what, v) in [
            ("max_depth", &maps.max_depth),
            ("max_speed", &maps.max_speed),
            ("arrival_time", &maps.arrival_time),
        ] {
            if v.len() != self.n_cells {
                return Err(OutputError::Shape {
                    target: path.display().to_string(),
                    what: what.into(),
                    expected: self.n_cells,
                    got: v.len(),
                });
            }
        }
        self.write_vtu(
            &path,
            vec![
                ("max_depth".into(), maps.max_depth.clone()),
                ("max_speed".into(), maps.max_speed.clone()),
                // never-reached cells carry the map fill value, never NaN
                (
                    "arrival_time".into(),
                    maps.arrival_time
                        .iter()
                        .map(|&t| {
                            if t.is_finite() {
                                t
                            } else {
                                super::MAP_FILL_VALUE
                            }
                        })
                        .collect(),
                ),
                ("bed".into(), self.bed.clone()),
            ],
        )
    }
}
