//! Boundary conditions, one per boundary tag (the physical-group name of the mesh lines).
//!
//! Each condition defines a *ghost state* outside a boundary edge from the inside state at
//! the edge; the solver then calls the same numerical flux as inside, so the boundary flux
//! is a real Riemann flux and its mass is booked in the mass balance.
//!
//! | kind | ghost state (normal n points out of the domain) |
//! |------|-----------------------------------------------|
//! | `wall` | same depth, normal velocity reversed (reflective, no mass flux) |
//! | `open` | copy of the inside state (transmissive) |
//! | `stage` | depth `max(0, η(t) − b)`, inside velocity (prescribed water level) |
//! | `inflow` | total discharge `Q(t)` (m³/s) spread uniformly over the tag's length: unit discharge `q = Q/L` into the domain; the depth follows from the outgoing Riemann invariant `u_n + 2√(gh)` (subcritical), or is the inside depth when that has no solution |

use std::path::Path;

use thiserror::Error;

/// A time series `t, value` read from a CSV file (linear interpolation, held constant
/// outside its range).
#[derive(Debug, Clone, PartialEq)]
pub struct TimeSeries {
    /// times (s), strictly increasing
    pub t: Vec<f64>,
    /// values
    pub v: Vec<f64>,
}

/// Error reading a time series.
#[derive(Debug, Error)]
#[error("{path}: {msg}")]
pub struct SeriesError {
    /// file
    pub path: String,
    /// what was wrong
    pub msg: String,
}

impl TimeSeries {
    /// A constant.
    pub fn constant(v: f64) -> Self {
        Self {
            t: vec![0.0],
            v: vec![v],
        }
    }
    /// Read a two-column CSV (`time,value`; a header line and `#` comments are allowed).
    pub fn read_csv(path: &Path) -> Result<Self, SeriesError> {
        let err = |msg: String| SeriesError {
            path: path.display().to_string(),
            msg,
        };
        let text = std::fs::read_to_string(path).map_err(|e| err(format!("cannot read: {e}")))?;
        let (mut t, mut v) = (Vec::new(), Vec::new());
        for (i, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let cols: Vec<&str> = line
                .split([',', ';', '\t', ' '])
                .filter(|s| !s.is_empty())
                .collect();
            let parsed: Option<(f64, f64)> = (cols.len() >= 2)
                .then(|| Some((cols[0].parse().ok()?, cols[1].parse().ok()?)))
                .flatten();
            match parsed {
                Some((a, b)) if a.is_finite() && b.is_finite() => {
                    if let Some(&last) = t.last() {
                        if a <= last {
                            return Err(err(format!(
                                "line {}: time {a} is not after {last}; times must increase",
                                i + 1
                            )));
                        }
                    }
                    t.push(a);
                    v.push(b);
                }
                _ if t.is_empty() && i == 0 => continue, // header
                _ => {
                    return Err(err(format!(
                        "line {}: expected `time,value` (two numbers), found `{line}`",
                        i + 1
                    )))
                }
            }
        }
        if t.is_empty() {
            return Err(err("no `time,value` rows found".into()));
        }
        Ok(Self { t, v })
    }
    /// Value at time `time`.
    pub fn at(&self, time: f64) -> f64 {
        let n = self.t.len();
        if time <= self.t[0] {
            return self.v[0];
        }
        if time >= self.t[n - 1] {
            return self.v[n - 1];
        }
        let k = self.t.partition_point(|&x| x <= time);
        let (t0, t1) = (self.t[k - 1], self.t[k]);
        let w = (time - t0) / (t1 - t0);
        self.v[k - 1] * (1.0 - w) + self.v[k] * w
    }
}

/// A boundary condition on one tag.
#[derive(Debug, Clone, PartialEq)]
pub enum BoundaryCondition {
    /// Reflective wall.
    Wall,
    /// Transmissive (zero-gradient) boundary.
    Open,
    /// Prescribed free-surface elevation η(t) (m).
    Stage(TimeSeries),
    /// Prescribed total inflow discharge Q(t) (m³/s) over the whole tag.
    Inflow(TimeSeries),
}

impl BoundaryCondition {
    /// Short name.
    pub fn kind(&self) -> &'static str {
        match self {
            BoundaryCondition::Wall => "wall",
            BoundaryCondition::Open => "open",
            BoundaryCondition::Stage(_) => "stage",
            BoundaryCondition::Inflow(_) => "inflow",
        }
    }
}

/// Ghost depth for an inflow of unit discharge `q ≥ 0` (into the domain) given the inside
/// state (depth `h`, outward normal velocity `un`): solves `−q/h_b + 2√(g h_b) = un + 2√(g h)`
/// on the subcritical branch by Newton's method; falls back to `max(h, (q²/g)^{1/3})`.
pub fn inflow_ghost_depth(q: f64, h: f64, un: f64, g: f64) -> f64 {
    let hc = (q * q / g).cbrt(); // critical depth
    if q <= 0.0 {
        return h;
    }
    let r = un + 2.0 * (g * h).sqrt();
    // f(hb) = -q/hb + 2 sqrt(g hb) - r, increasing in hb; subcritical root is >= hc
    let f = |hb: f64| -q / hb + 2.0 * (g * hb).sqrt() - r;
    if f(hc) > 0.0 {
        return h.max(hc);
    }
    let mut hb = (h.max(hc)) * 2.0 + 1e-3;
    for _ in 0..50 {
        let fv = f(hb);
        let df = q / (hb * hb) + (g / hb).sqrt();
        let next = (hb - fv / df).max(0.5 * (hb + hc));
        if (next - hb).abs() < 1e-14 * hb {
            hb = next;
            break;
        }
        hb = next;
    }
    hb
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn series_interpolates() {
        let s = TimeSeries {
            t: vec![0.0, 10.0],
            v: vec![1.0, 3.0],
        };
        assert_eq!(s.at(-1.0), 1.0);
        assert_eq!(s.at(5.0), 2.0);
        assert_eq!(s.at(20.0), 3.0);
    }
    #[test]
    fn inflow_depth_satisfies_invariant() {
        let (g, q, h, un) = (9.81, 0.18, 0.5, -0.3);
        let hb = inflow_ghost_depth(q, h, un, g);
        let res = -q / hb + 2.0 * (g * hb).sqrt() - (un + 2.0 * (g * h).sqrt());
        assert!(res.abs() < 1e-10, "{res}");
        assert!(hb >= (q * q / g).cbrt());
    }
    #[test]
    fn csv_errors_name_line() {
        let dir = std::env::temp_dir().join(format!("lahar_ts_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("bad.csv");
        std::fs::write(&p, "time,q\n0,1\n5,abc\n").unwrap();
        let e = TimeSeries::read_csv(&p).unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("bad.csv"), "{e}");
        std::fs::write(&p, "0,1\n0,2\n").unwrap();
        assert!(TimeSeries::read_csv(&p)
            .unwrap_err()
            .to_string()
            .contains("line 2"));
    }
}
