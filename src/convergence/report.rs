//! The report of a study: `convergence.md` (Markdown: meshes, summary, one section per
//! quantity with its chart), `convergence.csv` (one row per quantity: analysis, then one
//! column per mesh), `convergence_meshes.csv` (one row per mesh) and `charts/<quantity>.png`.
//! Files are written to a temporary name and renamed. Numbers that could not be computed are
//! empty cells (CSV) or `—` (Markdown), never NaN; the reason is in the note.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};

use super::richardson::{Analysis, Behaviour};
use super::{charts, quantities, QuantityValues, Study};

/// A number with six significant digits, in plain or scientific notation.
pub fn num(v: f64) -> String {
    if !v.is_finite() {
        return "—".into();
    }
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if (1e-3..1e6).contains(&a) {
        let digits = (5 - a.log10().floor() as i32).max(0) as usize;
        format!("{v:.digits$}")
    } else {
        format!("{v:.5e}")
    }
}

fn opt(v: Option<f64>) -> String {
    v.map_or("—".into(), num)
}

fn csv_opt(v: Option<f64>) -> String {
    v.filter(|x| x.is_finite())
        .map_or(String::new(), |x| format!("{x:e}"))
}

fn csv_quote(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn write_atomic(path: &Path, text: &str) -> Result<()> {
    let tmp = path.with_file_name(format!(
        ".{}.tmp",
        path.file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    ));
    std::fs::write(&tmp, text).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

/// Draw one chart per quantity into `<out>/charts/` (failures become warnings).
pub fn draw_charts(st: &mut Study) {
    let dir = st.out_dir.join("charts");
    if let Err(e) = std::fs::create_dir_all(&dir) {
        st.warnings
            .push(format!("no charts: cannot create {}: {e}", dir.display()));
        return;
    }
    let h: Vec<f64> = st.meshes.iter().map(|m| m.h).collect();
    for q in st.quantities.iter_mut() {
        let path = dir.join(format!("{}.png", q.key));
        let r = match &q.values {
            QuantityValues::Scalar(v) => {
                let (hh, ff): (Vec<f64>, Vec<f64>) = h
                    .iter()
                    .zip(v)
                    .filter_map(|(h, v)| v.as_ref().ok().map(|v| (*h, *v)))
                    .unzip();
                if ff.is_empty() {
                    continue;
                }
                charts::scalar_chart(&path, &q.name, &q.unit, &hh, &ff, &q.analysis)
            }
            QuantityValues::Field { differences, .. } => charts::field_chart(
                &path,
                &q.name,
                &q.unit,
                &h[..differences.len()],
                differences,
                &q.analysis,
            ),
        };
        match r {
            Ok(()) => q.chart = Some(path),
            Err(e) => st.warnings.push(format!("chart not drawn: {e}")),
        }
    }
}

fn verdict(a: &Analysis) -> String {
    match a.asymptotic_ratio {
        Some(x) if (x - 1.0).abs() <= 0.1 => {
            format!("{} (≈ 1: consistent with the asymptotic range)", num(x))
        }
        Some(x) => format!("{} (not ≈ 1: outside the asymptotic range)", num(x)),
        None => "—".into(),
    }
}

fn order_cell(a: &Analysis) -> String {
    match a.order {
        Some(p) if a.order_assumed => format!("{p} (assumed)"),
        Some(p) => format!("{p:.3}"),
        None => "—".into(),
    }
}

fn gci_cell(a: &Analysis) -> String {
    match (a.gci_fine, a.gci_fine_relative) {
        (Some(g), Some(r)) => format!("{} ({:.3} %)", num(g), 100.0 * r),
        (Some(g), None) => num(g),
        _ => match a.oscillation_band {
            Some(b)
                if matches!(
                    a.behaviour,
                    Behaviour::OscillatoryConvergence | Behaviour::OscillatoryDivergence
                ) =>
            {
                format!("± {} (oscillation band)", num(b))
            }
            _ => "—".into(),
        },
    }
}

/// The summary table printed by `lahar convergence` (plain text).
pub fn summary_table(st: &Study) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<44} {:>14} {:>14} {:>8} {:>12}  behaviour",
        "quantity", "finest", "extrapolated", "order", "GCI fine %"
    );
    for q in &st.quantities {
        let a = &q.analysis;
        let finest = match &q.values {
            QuantityValues::Scalar(v) => v
                .first()
                .and_then(|x| x.as_ref().ok())
                .map_or("—".into(), |x| num(*x)),
            QuantityValues::Field { differences, .. } => {
                format!("Δ {}", differences.first().map_or("—".into(), |d| num(*d)))
            }
        };
        let _ = writeln!(
            s,
            "{:<44} {:>14} {:>14} {:>8} {:>12}  {}",
            format!("{} ({})", q.name, q.unit),
            finest,
            opt(a.extrapolate),
            a.order.map_or("—".into(), |p| format!("{p:.3}")),
            a.gci_fine_relative
                .map_or("—".into(), |r| format!("{:.3}", 100.0 * r)),
            a.behaviour.describe()
        );
    }
    s
}

/// Write `convergence.md`, `convergence.csv` and `convergence_meshes.csv`.
pub fn write_reports(st: &Study) -> Result<()> {
    write_atomic(&st.report_md, &markdown(st))?;
    write_atomic(&st.report_csv, &csv(st))?;
    write_atomic(&st.out_dir.join("convergence_meshes.csv"), &meshes_csv(st))?;
    Ok(())
}

fn initial_volume(st: &Study, i: usize) -> f64 {
    quantities::volume(&st.meshes[i].mesh, &st.records[i].initial_depth)
}

/// The Markdown report.
pub fn markdown(st: &Study) -> String {
    let mut s = String::new();
    let d = &st.definitions;
    let _ = writeln!(s, "# Mesh convergence study: {}\n", st.scene.name);
    let _ = writeln!(
        s,
        "lahar {}, scene `{}`, {}; end time {} s. Threshold θ = {} m; flow direction d = ({:.4}, {:.4}), {}.\n",
        env!("CARGO_PKG_VERSION"),
        st.scene.path.display(),
        st.mode,
        st.scene.time.end,
        d.threshold,
        d.direction[0],
        d.direction[1],
        d.direction_source
    );
    let cached = st.from_cache.iter().filter(|c| **c).count();
    let _ = writeln!(
        s,
        "{} runs ({} from the cache); runs done here: {} at a time with {} thread(s) each. Numerical order of the scheme: {}.\n",
        st.meshes.len(),
        cached,
        st.schedule.jobs,
        st.schedule.threads_per_run,
        st.scene.numerics.order
    );
    let _ = writeln!(s, "## Meshes (finest first)\n");
    let _ = writeln!(
        s,
        "| mesh | cells | h (m) | r = h_next/h | steps | wall (s) | initial volume (m³) | balance error | run | source |"
    );
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---:|---:|---|---|");
    for (i, m) in st.meshes.iter().enumerate() {
        let r = st.records.get(i);
        let ratio = st
            .meshes
            .get(i + 1)
            .map_or("—".into(), |n| format!("{:.4}", n.h / m.h));
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {:.2e} | {} | `{}` |",
            m.label,
            m.mesh.n_cells(),
            num(m.h),
            ratio,
            r.map_or(0, |r| r.steps),
            r.map_or("—".into(), |r| format!("{:.2}", r.wall_seconds)),
            num(initial_volume(st, i)),
            r.map_or(0.0, |r| r.mass_error),
            if st.from_cache[i] { "cached" } else { "run" },
            m.source
        );
    }
    let small: Vec<String> = st
        .meshes
        .windows(2)
        .filter(|w| w[1].h / w[0].h < 1.3)
        .map(|w| format!("{}/{}", w[1].label, w[0].label))
        .collect();
    if !small.is_empty() {
        let _ = writeln!(
            s,
            "\nNote: refinement ratios below 1.3 ({}) make the observed order sensitive to noise (Celik et al. 2008 recommend r > 1.3).",
            small.join(", ")
        );
    }
    let _ = writeln!(s, "\n## Summary\n");
    let _ = writeln!(
        s,
        "| quantity | unit | finest mesh | extrapolated | observed order p | GCI of the finest mesh | behaviour |"
    );
    let _ = writeln!(s, "|---|---|---:|---:|---:|---:|---|");
    for q in &st.quantities {
        let a = &q.analysis;
        let finest = match &q.values {
            QuantityValues::Scalar(v) => v
                .first()
                .and_then(|x| x.as_ref().ok())
                .map_or("—".into(), |x| num(*x)),
            QuantityValues::Field { differences, .. } => format!(
                "‖Δ‖₁ = {}",
                differences.first().map_or("—".into(), |d| num(*d))
            ),
        };
        let _ = writeln!(
            s,
            "| [{}](#{}) | {} | {} | {} | {} | {} | {} |",
            q.name,
            q.key.replace('_', "-"),
            q.unit,
            finest,
            opt(a.extrapolate),
            order_cell(a),
            gci_cell(a),
            a.behaviour.describe()
        );
    }
    for q in &st.quantities {
        let a = &q.analysis;
        let _ = writeln!(
            s,
            "\n<a id=\"{}\"></a>\n### {} ({})\n",
            q.key.replace('_', "-"),
            q.name,
            q.unit
        );
        match &q.values {
            QuantityValues::Scalar(v) => {
                let _ = writeln!(s, "| mesh | h (m) | value |\n|---|---:|---:|");
                for (m, x) in st.meshes.iter().zip(v) {
                    let val = match x {
                        Ok(x) => num(*x),
                        Err(e) => format!("— ({e})"),
                    };
                    let _ = writeln!(s, "| {} | {} | {} |", m.label, num(m.h), val);
                }
            }
            QuantityValues::Field {
                differences,
                norm_fine,
            } => {
                let _ = writeln!(
                    s,
                    "| pair | h of the finer (m) | L1 difference (m) |\n|---|---:|---:|"
                );
                for (k, dd) in differences.iter().enumerate() {
                    let _ = writeln!(
                        s,
                        "| {} − {} | {} | {} |",
                        st.meshes[k].label,
                        st.meshes[k + 1].label,
                        num(st.meshes[k].h),
                        num(*dd)
                    );
                }
                let _ = writeln!(s, "\nL1 norm of the finest map: {} m.", num(*norm_fine));
            }
        }
        let _ = writeln!(s);
        let _ = writeln!(s, "- behaviour: {}", a.behaviour.describe());
        let _ = writeln!(s, "- order p: {}", order_cell(a));
        if matches!(q.values, QuantityValues::Scalar(_)) {
            let _ = writeln!(s, "- Richardson extrapolate: {}", opt(a.extrapolate));
        } else if let Some(g) = a.gci_fine {
            let _ = writeln!(
                s,
                "- estimated L1 error of the finest map: {} m",
                num(g / a.safety_factor)
            );
        }
        let _ = writeln!(
            s,
            "- GCI of the finest mesh (F_s = {}): {}",
            a.safety_factor,
            gci_cell(a)
        );
        if let Some(g) = a.gci_coarse {
            let _ = writeln!(s, "- GCI of the second mesh: {}", num(g));
        }
        if matches!(q.values, QuantityValues::Scalar(_)) {
            let _ = writeln!(
                s,
                "- asymptotic range, GCI₂₃/(r₂₁ᵖ GCI₁₂) (Roache; equals |f₁/f₂| when p is observed on the same three meshes): {}",
                verdict(a)
            );
        }
        if a.triple_orders.len() > 1 {
            let t: Vec<String> = a
                .triple_orders
                .iter()
                .enumerate()
                .map(|(k, p)| {
                    format!(
                        "{}–{}: {}",
                        st.meshes[k].label,
                        st.meshes[k + 2].label,
                        p.map_or("—".into(), |p| format!("{p:.3}"))
                    )
                })
                .collect();
            let _ = writeln!(
                s,
                "- observed order of each triple of meshes: {}",
                t.join(", ")
            );
        }
        let _ = writeln!(s, "- note: {}", a.note);
        if let Some(c) = &q.chart {
            let rel = c.strip_prefix(&st.out_dir).unwrap_or(c);
            let _ = writeln!(s, "\n![{}]({})", q.name, rel.display());
        }
    }
    let _ = writeln!(s, "\n## Definitions\n");
    let _ = writeln!(
        s,
        "h = (area / cells)^½. Reached cells: maximum depth > initial depth + θ. Runout: from the rear of the release area (cells with initial depth > θ; smallest d·x over their nodes) to the farthest point of the inundation contour along d. Inundated area: area of the reached cells. Deposit: cells with final depth > θ. Gauges: the series of the cell containing the gauge (arrival: first time the depth exceeds its initial value by θ, interpolated between records). Maps: transferred onto the coarsest mesh (area-weighted mean of the cells whose centroids fall in each coarse cell), compared as area-weighted L1 differences of successive meshes. Order, Richardson extrapolate and GCI after Roache (F_s = 1.25 for three or more meshes, 3 for two), convergence ratio R = ε₂₁/ε₃₂ after Stern et al. (2001). See docs/convergence.md."
    );
    if !st.warnings.is_empty() {
        let _ = writeln!(s, "\n## Warnings\n");
        for w in &st.warnings {
            let _ = writeln!(s, "- {w}");
        }
    }
    s
}

/// The quantity CSV.
pub fn csv(st: &Study) -> String {
    let mut s = String::from(
        "quantity,name,unit,kind,behaviour,observed_order,order_assumed,extrapolate,gci_fine,gci_fine_percent,gci_coarse,asymptotic_ratio,oscillation_band,safety_factor",
    );
    for m in &st.meshes {
        s.push(',');
        s.push_str(&csv_quote(&format!("value:{}", m.label)));
    }
    s.push_str(",note\n");
    for q in &st.quantities {
        let a = &q.analysis;
        let kind = match q.values {
            QuantityValues::Scalar(_) => "scalar",
            QuantityValues::Field { .. } => "field_l1_difference_to_next_coarser",
        };
        let _ = write!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            q.key,
            csv_quote(&q.name),
            csv_quote(&q.unit),
            kind,
            a.behaviour.key(),
            csv_opt(a.order),
            a.order_assumed,
            csv_opt(a.extrapolate),
            csv_opt(a.gci_fine),
            csv_opt(a.gci_fine_relative.map(|r| 100.0 * r)),
            csv_opt(a.gci_coarse),
            csv_opt(a.asymptotic_ratio),
            csv_opt(a.oscillation_band),
            a.safety_factor
        );
        match &q.values {
            QuantityValues::Scalar(v) => {
                for x in v {
                    s.push(',');
                    s.push_str(&csv_opt(x.as_ref().ok().copied()));
                }
            }
            QuantityValues::Field { differences, .. } => {
                for k in 0..st.meshes.len() {
                    s.push(',');
                    s.push_str(&csv_opt(differences.get(k).copied()));
                }
            }
        }
        s.push(',');
        s.push_str(&csv_quote(&a.note));
        s.push('\n');
    }
    s
}

/// The mesh CSV.
pub fn meshes_csv(st: &Study) -> String {
    let mut s = String::from(
        "mesh,cells,h_m,steps,wall_s,initial_volume_m3,balance_error,from_cache,cache_key,source\n",
    );
    for (i, m) in st.meshes.iter().enumerate() {
        let r = &st.records[i];
        let _ = writeln!(
            s,
            "{},{},{:e},{},{:e},{:e},{:e},{},{:016x},{}",
            csv_quote(&m.label),
            m.mesh.n_cells(),
            m.h,
            r.steps,
            r.wall_seconds,
            initial_volume(st, i),
            r.mass_error,
            st.from_cache[i],
            m.key,
            csv_quote(&m.source)
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_have_six_significant_digits() {
        assert_eq!(num(123.456789), "123.457");
        assert_eq!(num(0.0123456789), "0.0123457");
        assert_eq!(num(-2.5), "-2.50000");
        assert_eq!(num(1.5e7), "1.50000e7");
        assert_eq!(num(0.0), "0");
        assert_eq!(num(f64::NAN), "—");
    }
}
