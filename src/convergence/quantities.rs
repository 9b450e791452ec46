//! The quantities a mesh-convergence study compares, computed from the raw outputs of each run
//! ([`RunRecord`]).
//!
//! Definitions (threshold θ: the scene's `[output] arrival_threshold`, 0.01 m by default, or
//! `--threshold`):
//!
//! * **Release area**: the cells whose initial depth exceeds θ.
//! * **Reached cells**: the cells whose maximum depth over the run exceeds their initial depth
//!   by more than θ (so water at rest in a lake or ahead of a bore is not counted until the flow
//!   raises it). The maximum depth is taken after every time step.
//! * **Flow direction** d (unit vector): `--direction` (degrees anticlockwise from east), or
//!   from the depth-weighted centroid of the initial state to the area centroid of the reached
//!   cells on the finest mesh (the same d is used on every mesh).
//! * **Runout distance** L = s_front − s_rear along d (the L of the Heim/fahrböschung ratio
//!   H/L), where s_rear is the smallest d·x over the nodes of the release cells (the rear of the
//!   release area) and s_front the largest d·x over the reached-cell centroids and over the
//!   points of the inundation contour: on every interior edge between a reached cell c and a
//!   cell n that is not, the point x_c + t (x_n − x_c) where the linear interpolation of the
//!   excess e = max depth − initial depth − θ between the two centroids vanishes,
//!   t = e_c/(e_c − e_n). The contour point makes L continuous in the solution (no jump of a
//!   whole cell when one more cell is reached).
//! * **Inundated area**: the total area of the reached cells (m²).
//! * **Deposit area / volume at the end**: area of the cells whose final depth exceeds θ, and the
//!   volume Σ A h over them (m², m³).
//! * **Total volume at the end**: Σ A h over every cell (m³); the shallow-water member has one
//!   phase (water), later members add one volume per phase.
//! * **Gauges**: from the gauge series (`gauges.csv`, one record per `gauge_interval`, every
//!   step by default) of the cell containing the gauge: maximum depth, maximum speed over the
//!   records where the depth exceeds θ, and the arrival time: the first time the depth exceeds
//!   the gauge's initial depth by θ, interpolated linearly between records.
//! * **Maps on the coarsest mesh**: the maximum-depth and final-depth maps of every mesh are
//!   transferred onto the coarsest mesh (the area-weighted mean of the cells whose centroids lie
//!   in each coarsest cell: for nested meshes the exact restriction; a coarsest cell containing
//!   no centroid takes the value of the cell containing its own centroid) and compared as
//!   area-weighted L1 differences between successive meshes, ‖f_k − f_k+1‖ = Σ A |Δf| / Σ A.

use crate::mesh::{CellLocator, Mesh};

/// A gauge time series (the columns of `gauges.csv` that the study uses).
#[derive(Debug, Clone, PartialEq)]
pub struct GaugeSeries {
    /// Gauge name.
    pub name: String,
    /// World x (m).
    pub x: f64,
    /// World y (m).
    pub y: f64,
    /// Record times (s).
    pub time: Vec<f64>,
    /// Depth of the containing cell (m).
    pub depth: Vec<f64>,
    /// Speed of the containing cell (m/s).
    pub speed: Vec<f64>,
}

/// What one run left behind for the study (this is what the cache stores).
#[derive(Debug, Clone, PartialEq)]
pub struct RunRecord {
    /// Cells of the mesh.
    pub n_cells: usize,
    /// Time steps taken.
    pub steps: u64,
    /// Final time (s).
    pub end_time: f64,
    /// Wall seconds of the time loop.
    pub wall_seconds: f64,
    /// Relative volume-balance error reported by the run.
    pub mass_error: f64,
    /// Initial depth per cell (m).
    pub initial_depth: Vec<f64>,
    /// Final depth per cell (m).
    pub final_depth: Vec<f64>,
    /// Maximum depth per cell (m).
    pub max_depth: Vec<f64>,
    /// Maximum speed per wet cell (m/s).
    pub max_speed: Vec<f64>,
    /// Arrival time per cell at the scene's threshold (s; NaN where never reached).
    pub arrival_time: Vec<f64>,
    /// Gauge series, in the scene's order.
    pub gauges: Vec<GaugeSeries>,
}

/// The settings that turn raw outputs into quantities.
#[derive(Debug, Clone, PartialEq)]
pub struct Definitions {
    /// Depth threshold θ (m).
    pub threshold: f64,
    /// Unit flow direction d.
    pub direction: [f64; 2],
    /// How d was chosen (for the report).
    pub direction_source: String,
}

/// Volume Σ A h (m³).
pub fn volume(mesh: &Mesh, h: &[f64]) -> f64 {
    mesh.cell_area.iter().zip(h).map(|(a, h)| a * h).sum()
}

/// Reached cells (see the module documentation).
pub fn reached(rec: &RunRecord, threshold: f64) -> Vec<bool> {
    rec.max_depth
        .iter()
        .zip(&rec.initial_depth)
        .map(|(m, h0)| *m > h0 + threshold)
        .collect()
}

/// Depth-weighted centroid of the initial state (world), if there is any water.
pub fn initial_centroid(mesh: &Mesh, rec: &RunRecord) -> Option<[f64; 2]> {
    let mut s = [0.0; 2];
    let mut w = 0.0;
    for c in 0..mesh.n_cells() {
        let m = mesh.cell_area[c] * rec.initial_depth[c];
        let p = mesh.centroid_world(c);
        s[0] += m * p[0];
        s[1] += m * p[1];
        w += m;
    }
    (w > 0.0).then(|| [s[0] / w, s[1] / w])
}

/// Area centroid of the reached cells (world), if any cell was reached.
pub fn reached_centroid(mesh: &Mesh, rec: &RunRecord, threshold: f64) -> Option<[f64; 2]> {
    let r = reached(rec, threshold);
    let mut s = [0.0; 2];
    let mut w = 0.0;
    for c in (0..mesh.n_cells()).filter(|&c| r[c]) {
        let p = mesh.centroid_world(c);
        s[0] += mesh.cell_area[c] * p[0];
        s[1] += mesh.cell_area[c] * p[1];
        w += mesh.cell_area[c];
    }
    (w > 0.0).then(|| [s[0] / w, s[1] / w])
}

/// The automatic flow direction (see the module documentation), or `None` when it is not
/// defined (no water, nothing reached, or the two centroids coincide).
pub fn automatic_direction(mesh: &Mesh, rec: &RunRecord, threshold: f64) -> Option<[f64; 2]> {
    let a = initial_centroid(mesh, rec)?;
    let b = reached_centroid(mesh, rec, threshold)?;
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len = dx.hypot(dy);
    let bbox = mesh.bbox_world();
    let size = (bbox[2] - bbox[0]).hypot(bbox[3] - bbox[1]);
    (len > 1e-9 * size).then(|| [dx / len, dy / len])
}

/// Runout distance along `d` (m), or why it is not defined.
pub fn runout(mesh: &Mesh, rec: &RunRecord, defs: &Definitions) -> Result<f64, String> {
    let d = defs.direction;
    let thr = defs.threshold;
    let proj = |p: [f64; 2]| d[0] * p[0] + d[1] * p[1];
    let mut rear = f64::INFINITY;
    for c in 0..mesh.n_cells() {
        if rec.initial_depth[c] > thr {
            for k in mesh.triangles[c] {
                rear = rear.min(proj(mesh.to_world(mesh.nodes[k as usize])));
            }
        }
    }
    if !rear.is_finite() {
        return Err("no release area (no cell deeper than the threshold at the start)".into());
    }
    let r = reached(rec, thr);
    let excess = |c: usize| rec.max_depth[c] - rec.initial_depth[c] - thr;
    let mut front = f64::NEG_INFINITY;
    for c in (0..mesh.n_cells()).filter(|&c| r[c]) {
        let pc = mesh.centroid_world(c);
        front = front.max(proj(pc));
        for &e in &mesh.cell_edges[c] {
            if let Some(n) = mesh.neighbour(c, e as usize) {
                if !r[n] {
                    let (ec, en) = (excess(c), excess(n));
                    let t = (ec / (ec - en)).clamp(0.0, 1.0);
                    let pn = mesh.centroid_world(n);
                    front = front.max(proj([
                        pc[0] + t * (pn[0] - pc[0]),
                        pc[1] + t * (pn[1] - pc[1]),
                    ]));
                }
            }
        }
    }
    if !front.is_finite() {
        return Err("no cell was reached".into());
    }
    Ok(front - rear)
}

/// Inundated area (m²): area of the reached cells.
pub fn inundated_area(mesh: &Mesh, rec: &RunRecord, threshold: f64) -> f64 {
    let r = reached(rec, threshold);
    (0..mesh.n_cells())
        .filter(|&c| r[c])
        .map(|c| mesh.cell_area[c])
        .sum()
}

/// Deposit area (m²) and volume (m³) at the end.
pub fn deposit(mesh: &Mesh, rec: &RunRecord, threshold: f64) -> (f64, f64) {
    let mut a = 0.0;
    let mut v = 0.0;
    for c in 0..mesh.n_cells() {
        let h = rec.final_depth[c];
        if h > threshold {
            a += mesh.cell_area[c];
            v += mesh.cell_area[c] * h;
        }
    }
    (a, v)
}

/// Gauge quantities of one series.
#[derive(Debug, Clone, PartialEq)]
pub struct GaugeValues {
    /// Maximum depth (m).
    pub max_depth: Result<f64, String>,
    /// Maximum speed while wet (m/s).
    pub max_speed: Result<f64, String>,
    /// Arrival time (s).
    pub arrival: Result<f64, String>,
}

/// Gauge quantities (see the module documentation).
pub fn gauge_values(g: &GaugeSeries, threshold: f64) -> GaugeValues {
    if g.time.is_empty() {
        let e = || Err("no gauge records".to_string());
        return GaugeValues {
            max_depth: e(),
            max_speed: e(),
            arrival: e(),
        };
    }
    let max_depth = g.depth.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let wet_speed = g
        .depth
        .iter()
        .zip(&g.speed)
        .filter(|(h, _)| **h > threshold)
        .map(|(_, u)| *u)
        .fold(f64::NEG_INFINITY, f64::max);
    let level = g.depth[0] + threshold;
    let mut arrival = Err(format!(
        "never reached (depth never exceeded its initial {:.4} m by {threshold} m)",
        g.depth[0]
    ));
    for k in 1..g.time.len() {
        if g.depth[k] > level {
            let (h0, h1) = (g.depth[k - 1], g.depth[k]);
            let t = if h1 > h0 {
                ((level - h0) / (h1 - h0)).clamp(0.0, 1.0)
            } else {
                1.0
            };
            arrival = Ok(g.time[k - 1] + t * (g.time[k] - g.time[k - 1]));
            break;
        }
    }
    GaugeValues {
        max_depth: Ok(max_depth),
        max_speed: if wet_speed.is_finite() {
            Ok(wet_speed)
        } else {
            Err("never wet".into())
        },
        arrival,
    }
}

/// Transfer of cell values from one mesh onto the coarsest mesh.
#[derive(Debug, Clone)]
pub struct Transfer {
    /// Per coarse cell: (fine cell, weight) pairs with weights summing to 1; empty when the
    /// coarse cell could not be matched (left out of the norms).
    weights: Vec<Vec<(u32, f64)>>,
}

impl Transfer {
    /// The identity on the coarsest mesh itself.
    pub fn identity(n: usize) -> Self {
        Self {
            weights: (0..n).map(|c| vec![(c as u32, 1.0)]).collect(),
        }
    }

    /// Transfer from `fine` onto `coarse` (see the module documentation).
    pub fn new(fine: &Mesh, coarse: &Mesh, coarse_locator: &CellLocator) -> Self {
        let nc = coarse.n_cells();
        let mut weights: Vec<Vec<(u32, f64)>> = vec![Vec::new(); nc];
        for f in 0..fine.n_cells() {
            let p = fine.centroid_world(f);
            if let Some(c) = coarse_locator.locate(coarse, p[0], p[1]) {
                weights[c].push((f as u32, fine.cell_area[f]));
            }
        }
        let mut fine_locator = None;
        for (c, w) in weights.iter_mut().enumerate() {
            if w.is_empty() {
                let loc = fine_locator.get_or_insert_with(|| CellLocator::new(fine));
                let p = coarse.centroid_world(c);
                if let Some(f) = loc.locate(fine, p[0], p[1]) {
                    w.push((f as u32, 1.0));
                }
            } else {
                let s: f64 = w.iter().map(|x| x.1).sum();
                for x in w.iter_mut() {
                    x.1 /= s;
                }
            }
        }
        Self { weights }
    }

    /// Values on the coarsest mesh (`None` for unmatched cells).
    pub fn apply(&self, values: &[f64]) -> Vec<Option<f64>> {
        self.weights
            .iter()
            .map(|w| (!w.is_empty()).then(|| w.iter().map(|&(f, a)| a * values[f as usize]).sum()))
            .collect()
    }
}

/// Area-weighted L1 difference Σ A |a − b| / Σ A over the coarsest cells where both exist.
pub fn l1_difference(coarse: &Mesh, a: &[Option<f64>], b: &[Option<f64>]) -> f64 {
    let mut s = 0.0;
    let mut w = 0.0;
    for c in 0..coarse.n_cells() {
        if let (Some(x), Some(y)) = (a[c], b[c]) {
            s += coarse.cell_area[c] * (x - y).abs();
            w += coarse.cell_area[c];
        }
    }
    if w > 0.0 {
        s / w
    } else {
        0.0
    }
}

/// Area-weighted L1 norm Σ A |a| / Σ A over the coarsest cells where `a` exists.
pub fn l1_norm(coarse: &Mesh, a: &[Option<f64>]) -> f64 {
    let zero = vec![Some(0.0); a.len()];
    l1_difference(coarse, a, &zero)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::convergence::refinement::refine_uniform;
    use crate::mesh::MeshSource;

    fn record(
        mesh: &Mesh,
        h0: impl Fn([f64; 2]) -> f64,
        hmax: impl Fn([f64; 2]) -> f64,
    ) -> RunRecord {
        let n = mesh.n_cells();
        let c: Vec<[f64; 2]> = (0..n).map(|c| mesh.centroid_world(c)).collect();
        RunRecord {
            n_cells: n,
            steps: 1,
            end_time: 1.0,
            wall_seconds: 0.0,
            mass_error: 0.0,
            initial_depth: c.iter().map(|p| h0(*p)).collect(),
            final_depth: c.iter().map(|p| h0(*p)).collect(),
            max_depth: c.iter().map(|p| hmax(*p)).collect(),
            max_speed: vec![0.0; n],
            arrival_time: vec![f64::NAN; n],
            gauges: vec![],
        }
    }

    #[test]
    fn runout_of_a_linear_ramp_is_exact() {
        // release on x < 2 (rear at x = 0); maximum depth rise 1 - x/8 (threshold 0.25 crosses
        // at x = 6): the contour interpolation is exact for a linear excess
        let (m, _) = Mesh::build(&MeshSource::rectangle(0.0, 0.0, 10.0, 1.0, 40, 3, 0.2)).unwrap();
        let rec = record(
            &m,
            |p| if p[0] < 2.0 { 1.0 } else { 0.0 },
            |p| {
                let base = if p[0] < 2.0 { 1.0 } else { 0.0 };
                base + (1.0 - p[0] / 8.0)
            },
        );
        let defs = Definitions {
            threshold: 0.25,
            direction: [1.0, 0.0],
            direction_source: "test".into(),
        };
        let l = runout(&m, &rec, &defs).unwrap();
        assert!((l - 6.0).abs() < 1e-9, "{l}");
        let d = automatic_direction(&m, &rec, 0.25).unwrap();
        assert!(d[0] > 0.999, "{d:?}");
        // inundated area: cells with centroid x < 6
        let a = inundated_area(&m, &rec, 0.25);
        assert!((a - 6.0).abs() < 0.3, "{a}");
    }

    #[test]
    fn runout_without_release_or_reach_says_why() {
        let (m, _) = Mesh::build(&MeshSource::rectangle(0.0, 0.0, 1.0, 1.0, 2, 2, 0.0)).unwrap();
        let defs = Definitions {
            threshold: 0.01,
            direction: [1.0, 0.0],
            direction_source: "test".into(),
        };
        let dry = record(&m, |_| 0.0, |_| 0.0);
        assert!(runout(&m, &dry, &defs).unwrap_err().contains("release"));
        let still = record(&m, |_| 1.0, |_| 1.0);
        assert!(runout(&m, &still, &defs).unwrap_err().contains("reached"));
    }

    #[test]
    fn gauge_arrival_is_interpolated() {
        let g = GaugeSeries {
            name: "g".into(),
            x: 0.0,
            y: 0.0,
            time: vec![0.0, 1.0, 2.0, 3.0],
            depth: vec![0.1, 0.1, 0.2, 0.5],
            speed: vec![0.0, 0.0, 1.0, 2.0],
        };
        let v = gauge_values(&g, 0.05);
        assert!((v.arrival.unwrap() - 1.5).abs() < 1e-12);
        assert_eq!(v.max_depth.unwrap(), 0.5);
        assert_eq!(v.max_speed.unwrap(), 2.0);
        let dry = GaugeSeries {
            depth: vec![0.0; 4],
            ..g
        };
        let v = gauge_values(&dry, 0.05);
        assert!(v.arrival.is_err() && v.max_speed.is_err());
    }

    #[test]
    fn transfer_of_nested_meshes_is_the_exact_restriction() {
        let (m0, _) = Mesh::build(&MeshSource::rectangle(0.0, 0.0, 2.0, 1.0, 4, 2, 0.25)).unwrap();
        let (m1, _) = Mesh::build(&refine_uniform(&m0)).unwrap();
        let loc = CellLocator::new(&m0);
        let t = Transfer::new(&m1, &m0, &loc);
        // a linear field: the area mean over the four children equals the parent centroid value
        let f = |p: [f64; 2]| 3.0 * p[0] - p[1];
        let v1: Vec<f64> = (0..m1.n_cells()).map(|c| f(m1.centroid_world(c))).collect();
        let on0 = t.apply(&v1);
        for (c, v) in on0.iter().enumerate() {
            assert!((v.unwrap() - f(m0.centroid_world(c))).abs() < 1e-12);
        }
        let v0: Vec<Option<f64>> = (0..m0.n_cells())
            .map(|c| Some(f(m0.centroid_world(c))))
            .collect();
        assert!(l1_difference(&m0, &on0, &v0) < 1e-12);
        let ones = vec![Some(1.0); m0.n_cells()];
        assert!((l1_norm(&m0, &ones) - 1.0).abs() < 1e-14);
    }
}

/// Error reading a `gauges.csv` written by a run.
#[derive(Debug, thiserror::Error)]
pub enum GaugeCsvError {
    /// The file cannot be read.
    #[error("{path}: cannot read the gauge series: {source}")]
    Io {
        /// the file
        path: String,
        /// cause
        source: std::io::Error,
    },
    /// A line does not have the expected form.
    #[error("{path}, line {line}: {what}")]
    Format {
        /// the file
        path: String,
        /// 1-based line
        line: usize,
        /// what was expected
        what: String,
    },
}

/// Split one CSV line (double-quoted fields may hold commas and `""`).
fn split_csv(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(ch) = chars.next() {
        match (ch, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            (c, _) => cur.push(c),
        }
    }
    out.push(cur);
    out
}

/// Read the `time [s],gauge,x [m],y [m],cell,…` file written by the gauge recorder: the depth
/// (`depth [m]`) and speed (`speed [m s-1]`) columns of every gauge, in the order the gauges
/// first appear.
pub fn read_gauges_csv(path: &std::path::Path) -> Result<Vec<GaugeSeries>, GaugeCsvError> {
    let p = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| GaugeCsvError::Io {
        path: p.clone(),
        source,
    })?;
    let bad = |line: usize, what: String| GaugeCsvError::Format {
        path: p.clone(),
        line,
        what,
    };
    let mut lines = text.lines();
    let header = split_csv(lines.next().unwrap_or(""));
    let col = |prefix: &str| header.iter().position(|h| h.starts_with(prefix));
    let (Some(ct), Some(cg), Some(cx), Some(cy), Some(cd), Some(cs)) = (
        col("time"),
        col("gauge"),
        col("x ["),
        col("y ["),
        col("depth ["),
        col("speed ["),
    ) else {
        return Err(bad(
            1,
            format!("expected a header with time, gauge, x, y, depth and speed columns, found {header:?}"),
        ));
    };
    let mut out: Vec<GaugeSeries> = Vec::new();
    for (i, line) in lines.enumerate() {
        let ln = i + 2;
        if line.trim().is_empty() {
            continue;
        }
        let f = split_csv(line);
        if f.len() != header.len() {
            return Err(bad(
                ln,
                format!("{} fields, expected {}", f.len(), header.len()),
            ));
        }
        let num = |k: usize| {
            f[k].trim().parse::<f64>().map_err(|_| {
                bad(
                    ln,
                    format!("column `{}`: `{}` is not a number", header[k], f[k]),
                )
            })
        };
        let (t, x, y, d, s) = (num(ct)?, num(cx)?, num(cy)?, num(cd)?, num(cs)?);
        let name = &f[cg];
        let g = match out.iter_mut().position(|g| &g.name == name) {
            Some(k) => &mut out[k],
            None => {
                out.push(GaugeSeries {
                    name: name.clone(),
                    x,
                    y,
                    time: Vec::new(),
                    depth: Vec::new(),
                    speed: Vec::new(),
                });
                out.last_mut().expect("just pushed")
            }
        };
        g.time.push(t);
        g.depth.push(d);
        g.speed.push(s);
    }
    Ok(out)
}

#[cfg(test)]
mod csv_tests {
    use super::*;

    #[test]
    fn gauges_csv_with_quoted_names() {
        let dir = std::env::temp_dir().join(format!("lahar_gcsv_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("gauges.csv");
        std::fs::write(
            &p,
            "time [s],gauge,x [m],y [m],cell,depth [m],eta [m],u_x [m s-1],u_y [m s-1],speed [m s-1]\n0,a,1,2,5,0.1,0.1,0,0,0\n0,\"b, \"\"q\"\"\",3,4,6,0.2,0.2,0,0,0\n1,a,1,2,5,0.3,0.3,1,0,1\n1,\"b, \"\"q\"\"\",3,4,6,0.4,0.4,0,2,2\n",
        )
        .unwrap();
        let g = read_gauges_csv(&p).unwrap();
        assert_eq!(g.len(), 2);
        assert_eq!(g[1].name, "b, \"q\"");
        assert_eq!(g[1].speed, vec![0.0, 2.0]);
        assert_eq!(g[0].depth, vec![0.1, 0.3]);
        std::fs::write(
            &p,
            "time [s],gauge,x [m],y [m],cell,depth [m],speed [m s-1]\n0,a,1,2,5,zz,0\n",
        )
        .unwrap();
        let e = read_gauges_csv(&p).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("depth"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
