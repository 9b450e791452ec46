//! PNG charts of each quantity against the representative mesh size h.
//!
//! Scalars: the value on each mesh (dots joined by a line) against h, the Richardson
//! extrapolate at h = 0 (a diamond), the fitted curve f* + (f₁ − f*)(h/h₁)ᵖ for monotone
//! convergence, and the GCI band of the finest mesh as an error bar. Fields: the L1 difference
//! between successive meshes against the h of the finer mesh of each pair, log–log, with a
//! line of the observed slope. Written to a temporary name and renamed.

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use super::richardson::{Analysis, Behaviour};

const BLUE: RGBColor = RGBColor(0, 90, 181);
const RED: RGBColor = RGBColor(220, 50, 32);
const GREY: RGBColor = RGBColor(120, 120, 120);

fn temporary_name(path: &Path) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    // keep the extension last: the encoder picks the format from it
    path.with_file_name(format!(".{stem}.tmp{}.png", std::process::id()))
}

fn commit(path: &Path, drawn: Result<(), String>) -> Result<(), String> {
    let tmp = temporary_name(path);
    match drawn {
        Ok(()) => std::fs::rename(&tmp, path).map_err(|e| format!("{}: {e}", path.display())),
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(format!("{}: {e}", path.display()))
        }
    }
}

fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

fn order_text(a: &Analysis) -> String {
    match a.order {
        Some(p) if a.order_assumed => format!("{}, order {p:.2} assumed", a.behaviour.describe()),
        Some(p) => format!("{}, observed order {p:.2}", a.behaviour.describe()),
        None => a.behaviour.describe().to_string(),
    }
}

fn tick(v: f64, span: f64) -> String {
    let m = v.abs();
    if m != 0.0 && !(1e-3..1e5).contains(&m) || span < 1e-3 * m.max(1e-300) {
        format!("{v:.4e}")
    } else if span >= 10.0 {
        format!("{v:.1}")
    } else if span >= 0.1 {
        format!("{v:.3}")
    } else {
        format!("{v:.5}")
    }
}

/// Chart of a scalar quantity. `h` and `values` finest first (only meshes with a value).
pub fn scalar_chart(
    path: &Path,
    title: &str,
    unit: &str,
    h: &[f64],
    values: &[f64],
    a: &Analysis,
) -> Result<(), String> {
    let tmp = temporary_name(path);
    let drawn = draw_scalar(&tmp, title, unit, h, values, a);
    commit(path, drawn)
}

fn draw_scalar(
    path: &Path,
    title: &str,
    unit: &str,
    h: &[f64],
    values: &[f64],
    a: &Analysis,
) -> Result<(), String> {
    if h.is_empty() {
        return Err("no values to draw".into());
    }
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let h_max = h.iter().cloned().fold(0.0, f64::max);
    let mut lo = values.iter().cloned().fold(f64::INFINITY, f64::min);
    let mut hi = values.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    if let Some(x) = a.extrapolate {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    if let Some(g) = a.gci_fine {
        lo = lo.min(values[0] - g);
        hi = hi.max(values[0] + g);
    }
    let span = (hi - lo).max(1e-9 * hi.abs().max(1e-300));
    let (lo, hi) = (lo - 0.08 * span, hi + 0.08 * span);
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("{title}: {}", order_text(a)), ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(90)
        .build_cartesian_2d(0.0..1.08 * h_max, lo..hi)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("representative mesh size h = (area / cells)^1/2 (m)")
        .y_desc(format!("{title} ({unit})"))
        .x_label_formatter(&|x| tick(*x, h_max))
        .y_label_formatter(&|y| tick(*y, hi - lo))
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    let pts: Vec<(f64, f64)> = h.iter().cloned().zip(values.iter().cloned()).collect();
    chart
        .draw_series(LineSeries::new(pts.clone(), BLUE.stroke_width(2)))
        .map_err(err)?
        .label("value on each mesh")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
    chart
        .draw_series(pts.iter().map(|p| Circle::new(*p, 5, BLUE.filled())))
        .map_err(err)?;
    if let (Some(x), Some(p), Behaviour::MonotoneConvergence | Behaviour::TwoMeshes) =
        (a.extrapolate, a.order, a.behaviour)
    {
        let curve: Vec<(f64, f64)> = (0..=100)
            .map(|k| {
                let hh = h_max * k as f64 / 100.0;
                (hh, x + (values[0] - x) * (hh / h[0]).powf(p))
            })
            .collect();
        chart
            .draw_series(LineSeries::new(curve, GREY.stroke_width(1)))
            .map_err(err)?
            .label("f* + C h^p")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], GREY.stroke_width(1)));
    }
    if let Some(x) = a.extrapolate {
        let d = 7;
        chart
            .draw_series(std::iter::once(
                EmptyElement::at((0.0, x))
                    + Polygon::new(vec![(0, -d), (d, 0), (0, d), (-d, 0)], RED.filled()),
            ))
            .map_err(err)?
            .label("Richardson extrapolate")
            .legend(|(x, y)| Circle::new((x + 10, y), 5, RED.filled()));
    }
    if let Some(g) = a.gci_fine.filter(|g| *g > 0.0) {
        let (x, y) = (h[0], values[0]);
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(x, y - g), (x, y + g)],
                RED.stroke_width(2),
            )))
            .map_err(err)?
            .label("GCI of the finest mesh")
            .legend(|(x, y)| {
                PathElement::new(vec![(x + 10, y - 6), (x + 10, y + 6)], RED.stroke_width(2))
            });
    }
    if let Some(b) = a.oscillation_band.filter(|b| *b > 0.0) {
        let mid = {
            let k = values.len().min(3);
            let lo = values[..k].iter().cloned().fold(f64::INFINITY, f64::min);
            lo + b
        };
        for y in [mid - b, mid + b] {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(0.0, y), (1.08 * h_max, y)],
                    6,
                    4,
                    GREY.stroke_width(1),
                ))
                .map_err(err)?;
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .position(if values.last() > values.first() {
            SeriesLabelPosition::LowerRight
        } else {
            SeriesLabelPosition::UpperRight
        })
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

/// Chart of a field's L1 differences: `h[k]` the size of the finer mesh of pair k and
/// `d[k]` its L1 difference, finest first (positive values only are drawn).
pub fn field_chart(
    path: &Path,
    title: &str,
    unit: &str,
    h: &[f64],
    d: &[f64],
    a: &Analysis,
) -> Result<(), String> {
    let tmp = temporary_name(path);
    let drawn = draw_field(&tmp, title, unit, h, d, a);
    commit(path, drawn)
}

fn draw_field(
    path: &Path,
    title: &str,
    unit: &str,
    h: &[f64],
    d: &[f64],
    a: &Analysis,
) -> Result<(), String> {
    let pts: Vec<(f64, f64)> = h
        .iter()
        .cloned()
        .zip(d.iter().cloned())
        .filter(|(_, d)| *d > 0.0)
        .collect();
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    if pts.is_empty() {
        root.draw(&Text::new(
            format!("{title}: all differences are zero"),
            (40, 280),
            ("sans-serif", 20),
        ))
        .map_err(err)?;
        root.present().map_err(err)?;
        return Ok(());
    }
    // log–log, drawn as a linear chart of log10 values (labels show the values themselves)
    let lg: Vec<(f64, f64)> = pts.iter().map(|(x, y)| (x.log10(), y.log10())).collect();
    let (xl, xh) = lg
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, u), p| {
            (l.min(p.0), u.max(p.0))
        });
    let (yl, yh) = lg
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, u), p| {
            (l.min(p.1), u.max(p.1))
        });
    let pad = |l: f64, u: f64| {
        let m = 0.5 * (l + u);
        let half = (0.5 * (u - l)).max(0.25) * 1.2;
        (m - half, m + half)
    };
    let (xl, xh) = pad(xl, xh);
    let (yl, yh) = pad(yl, yh);
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("{title}: {}", order_text(a)), ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(90)
        .build_cartesian_2d(xl..xh, yl..yh)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("h of the finer mesh of the pair (m), log scale")
        .y_desc(format!(
            "L1 difference of successive meshes ({unit}), log scale"
        ))
        .x_label_formatter(&|x| format!("{:.3e}", 10f64.powf(*x)))
        .y_label_formatter(&|y| format!("{:.2e}", 10f64.powf(*y)))
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    chart
        .draw_series(LineSeries::new(lg.clone(), BLUE.stroke_width(2)))
        .map_err(err)?
        .label("‖f_k − f_k+1‖₁ on the coarsest mesh")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
    chart
        .draw_series(lg.iter().map(|p| Circle::new(*p, 5, BLUE.filled())))
        .map_err(err)?;
    if let Some(p) = a.order {
        let (x0, y0) = lg[0];
        let line: Vec<(f64, f64)> = [xl, xh].iter().map(|&x| (x, y0 + p * (x - x0))).collect();
        chart
            .draw_series(DashedLineSeries::new(line, 6, 4, GREY.stroke_width(1)))
            .map_err(err)?
            .label(format!("slope {p:.2}"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], GREY.stroke_width(1)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .position(SeriesLabelPosition::LowerRight)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}
