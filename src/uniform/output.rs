//! CSV and PNG outputs of the uniform runs.
//!
//! One CSV per run, columns (SI units) `t, phi, v, u, h_m, p_s_b, p_e_b, phi_ceq, V_f` then
//! `v_minus_u, gamma_dot, tan_psi, tan_delta_eff, Phi, phi_h_m`; `u` and `v_minus_u` are absent
//! for the single-velocity Iverson–George model. One PNG per data set with the same quantities
//! against log time, one line per model, in the manner of figures 3–9 of the paper (the
//! dotted horizontal lines are the exact steady states (5.21)–(5.23)).
//!
//! Both are written to a temporary name in the destination folder and renamed.

use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use plotters::prelude::*;
use thiserror::Error;

use super::models::{OutputRow, RunResult, SteadyState};

/// Errors writing outputs.
#[derive(Debug, Error)]
pub enum OutputError {
    /// File-system error on a named file.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: io::Error,
    },
    /// Chart rendering error.
    #[error("cannot draw chart {path}: {message}")]
    Chart {
        /// The file.
        path: PathBuf,
        /// The plotters error.
        message: String,
    },
}

fn temporary_name(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    // keep the extension last: the PNG encoder picks the format from it
    let (stem, ext) = match name.rsplit_once('.') {
        Some((stem, ext)) => (stem.to_string(), format!(".{ext}")),
        None => (name.clone(), String::new()),
    };
    path.with_file_name(format!(".{stem}.tmp{}{ext}", std::process::id()))
}

fn io_error(path: &Path) -> impl FnOnce(io::Error) -> OutputError + '_ {
    move |source| OutputError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// The CSV header for a run (`with_u`: whether the model has a fluid velocity).
pub fn csv_header(with_u: bool) -> String {
    let mut columns = vec!["t", "phi", "v"];
    if with_u {
        columns.push("u");
    }
    columns.extend(["h_m", "p_s_b", "p_e_b", "phi_ceq", "V_f"]);
    if with_u {
        columns.push("v_minus_u");
    }
    columns.extend(["gamma_dot", "tan_psi", "tan_delta_eff", "Phi", "phi_h_m"]);
    columns.join(",")
}

/// One CSV line (full round-trip precision).
pub fn csv_line(row: &OutputRow) -> String {
    let mut values = vec![row.t, row.phi, row.v];
    if let Some(u) = row.u {
        values.push(u);
    }
    values.extend([row.h_m, row.p_s_b, row.p_e_b, row.phi_ceq, row.v_f]);
    if let Some(u) = row.u {
        values.push(row.v - u);
    }
    values.extend([
        row.gamma_dot,
        row.tan_psi,
        row.tan_delta_eff,
        row.dilatancy,
        row.solid_volume,
    ]);
    values
        .iter()
        .map(|v| format!("{v:e}"))
        .collect::<Vec<_>>()
        .join(",")
}

/// Writes the CSV of a run to `path` (atomically).
pub fn write_csv(path: &Path, result: &RunResult) -> Result<(), OutputError> {
    let temporary = temporary_name(path);
    let write = || -> io::Result<()> {
        let mut out = BufWriter::new(fs::File::create(&temporary)?);
        writeln!(out, "{}", csv_header(result.model.has_fluid_velocity()))?;
        for row in &result.rows {
            writeln!(out, "{}", csv_line(row))?;
        }
        out.into_inner().map_err(|e| e.into_error())?.sync_all()?;
        Ok(())
    };
    if let Err(e) = write() {
        let _ = fs::remove_file(&temporary);
        return Err(io_error(path)(e));
    }
    fs::rename(&temporary, path).map_err(io_error(path))
}

/// One quantity of the chart.
struct Panel {
    title: &'static str,
    value: fn(&OutputRow) -> Option<f64>,
    steady: fn(&SteadyState) -> Option<f64>,
}

const PANELS: [Panel; 8] = [
    Panel {
        title: "phi",
        value: |r| Some(r.phi),
        steady: |s| Some(s.phi),
    },
    Panel {
        title: "phi_ceq",
        value: |r| Some(r.phi_ceq),
        steady: |s| Some(s.phi),
    },
    Panel {
        title: "v (m/s)",
        value: |r| Some(r.v),
        steady: |s| Some(s.v),
    },
    Panel {
        title: "u (m/s)",
        value: |r| r.u,
        steady: |s| Some(s.v),
    },
    Panel {
        title: "h_m (m)",
        value: |r| Some(r.h_m),
        steady: |s| Some(s.h_m),
    },
    Panel {
        title: "p_s_b (Pa)",
        value: |r| Some(r.p_s_b),
        steady: |s| Some(s.p_s_b),
    },
    Panel {
        title: "p_e_b (Pa)",
        value: |r| Some(r.p_e_b),
        steady: |_| Some(0.0),
    },
    Panel {
        title: "V_f (m/s)",
        value: |r| Some(r.v_f),
        steady: |_| None,
    },
];

/// The panel that carries the legend (its curves rise from the lower left).
const LEGEND_PANEL: &str = "v (m/s)";

/// Tick label of `y` on an axis whose largest magnitude is `axis_max` and span `span`: one
/// format per axis, 4 significant digits, exact zero for rounding noise.
fn format_tick(y: f64, axis_max: f64, span: f64) -> String {
    if y.abs() <= 1e-9 * span {
        "0".to_string()
    } else if (1e-2..1e4).contains(&axis_max) {
        let decimals = (3 - axis_max.log10().floor() as i32).max(0) as usize;
        format!("{y:.decimals$}")
    } else {
        format!("{y:.3e}")
    }
}

const COLOURS: [RGBColor; 6] = [
    RGBColor(0, 90, 181),
    RGBColor(220, 50, 32),
    RGBColor(0, 150, 60),
    RGBColor(150, 60, 170),
    RGBColor(230, 140, 0),
    RGBColor(60, 60, 60),
];

/// Draws the chart of one data set: the quantities against log t, one line per run, with the
/// steady states of each run as dotted lines. `title` heads the figure.
pub fn write_chart(
    path: &Path,
    title: &str,
    runs: &[(&RunResult, Option<SteadyState>)],
) -> Result<(), OutputError> {
    let temporary = temporary_name(path);
    let result = draw_chart(&temporary, title, runs);
    match result {
        Ok(()) => fs::rename(&temporary, path).map_err(io_error(path)),
        Err(message) => {
            let _ = fs::remove_file(&temporary);
            Err(OutputError::Chart {
                path: path.to_path_buf(),
                message,
            })
        }
    }
}

fn draw_chart(
    path: &Path,
    title: &str,
    runs: &[(&RunResult, Option<SteadyState>)],
) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let root = BitMapBackend::new(path, (1800, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let root = root
        .titled(title, ("sans-serif", 26))
        .map_err(|e| err(&e))?;
    let (t_min, t_max) = runs
        .iter()
        .flat_map(|(r, _)| r.rows.iter().map(|row| row.t))
        .filter(|t| *t > 0.0)
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), t| {
            (lo.min(t), hi.max(t))
        });
    if !(t_min < t_max) {
        return Err("no positive output times".to_string());
    }
    let areas = root.split_evenly((2, 4));
    for (panel, area) in PANELS.iter().zip(areas.iter()) {
        let mut y_min = f64::INFINITY;
        let mut y_max = f64::NEG_INFINITY;
        for (run, steady) in runs {
            for row in run.rows.iter().filter(|r| r.t > 0.0) {
                if let Some(v) = (panel.value)(row) {
                    y_min = y_min.min(v);
                    y_max = y_max.max(v);
                }
            }
            if let Some(s) = steady.as_ref().and_then(|s| (panel.steady)(s)) {
                if (panel.value)(run.last()).is_some() {
                    y_min = y_min.min(s);
                    y_max = y_max.max(s);
                }
            }
        }
        if !y_min.is_finite() {
            continue; // no model has this quantity
        }
        let span = (y_max - y_min).max(1e-12 * y_max.abs().max(1e-30));
        let (y_lo, y_hi) = (y_min - 0.05 * span, y_max + 0.05 * span);
        let mut chart = ChartBuilder::on(area)
            .caption(panel.title, ("sans-serif", 20))
            .margin(8)
            .x_label_area_size(35)
            .y_label_area_size(80)
            .build_cartesian_2d((t_min..t_max).log_scale(), y_lo..y_hi)
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .x_label_formatter(&|t| format!("{t:.0e}"))
            .y_label_formatter(&|y| format_tick(*y, y_lo.abs().max(y_hi.abs()), y_hi - y_lo))
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|e| err(&e))?;
        for (i, (run, steady)) in runs.iter().enumerate() {
            let colour = COLOURS[i % COLOURS.len()];
            let points: Vec<(f64, f64)> = run
                .rows
                .iter()
                .filter(|r| r.t > 0.0)
                .filter_map(|r| (panel.value)(r).map(|v| (r.t, v)))
                .collect();
            if points.is_empty() {
                continue;
            }
            chart
                .draw_series(LineSeries::new(points, colour.stroke_width(2)))
                .map_err(|e| err(&e))?
                .label(run.model.label())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
            if let Some(s) = steady.as_ref().and_then(|s| (panel.steady)(s)) {
                let dots: Vec<(f64, f64)> = (0..=60)
                    .map(|k| {
                        let t = t_min * (t_max / t_min).powf(k as f64 / 60.0);
                        (t, s)
                    })
                    .collect();
                chart
                    .draw_series(dots.into_iter().map(|p| Circle::new(p, 1, colour.filled())))
                    .map_err(|e| err(&e))?;
            }
        }
        if panel.title != LEGEND_PANEL {
            continue;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 12))
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}
