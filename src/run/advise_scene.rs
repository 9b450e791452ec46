//! `lahar advise SCENE`: read a scene as `lahar run` would (mesh, bed, material, initial
//! mixture and releases; no output is touched), compute its dimensionless numbers (drag
//! number (3.42), t_rel (5.17), t_crit, t_visc (5.16), §5.4) and say which member of the
//! hierarchy is the simplest valid one for it, and why.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Result;

use super::two_phase::setup_two_phase;
use super::{prepare_base, Base};
use crate::advise::{numerics_advice, NumericsScene};
use crate::gmsh::load_mesh;
use crate::mesh::Mesh;
use crate::scene::{ModelKind, Scene};
use crate::solver::two_phase::Member;

/// Median of a list (0 when empty).
fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The steepest bed slope |Δb|/distance between the given cells and their neighbours.
fn steepest_slope(m: &Mesh, bed: &[f64], cells: &[usize]) -> f64 {
    let mut s = 0.0f64;
    for &c in cells {
        for &e in &m.cell_edges[c] {
            if let Some(nb) = m.neighbour(c, e as usize) {
                let (p, q) = (m.cell_centroid[c], m.cell_centroid[nb]);
                let d = (p[0] - q[0]).hypot(p[1] - q[1]);
                if d > 0.0 {
                    s = s.max((bed[c] - bed[nb]).abs() / d);
                }
            }
        }
    }
    s
}

/// The numerics advice (where the default options fail for this scene, from the stress suite).
fn numerics_lines(out: &mut String, ns: &NumericsScene) {
    let _ = writeln!(
        out,
        "numerics (typical thickness {:.3} m, steepest bed slope {:.3}, cell size {:.2} m):",
        ns.thickness, ns.bed_slope, ns.cell_size
    );
    let advice = numerics_advice(ns);
    if advice.is_empty() {
        let _ = writeln!(
            out,
            "  the default options hold for these scales (docs/stress.md)"
        );
    }
    for a in advice {
        let _ = writeln!(out, "  {a}");
    }
}

/// The advice for a scene, as printed by `lahar advise`.
pub fn advise_scene(scene_path: &Path) -> Result<String> {
    let scene = Scene::read(scene_path)?;
    let (mesh, report) = load_mesh(&scene.mesh.file)?;
    let kind = scene.model.kind;
    let mut out = String::new();
    let _ = writeln!(out, "scene {} ({})", scene_path.display(), scene.name);
    if kind == ModelKind::ShallowWater {
        let _ = writeln!(
            out,
            "model asked: shallow-water. The scene has no mixture layer (φ ≡ 0, paper §4.6): shallow water is the simplest valid member."
        );
        let numerics = scene.numerics.clone();
        let prep = super::prepare_with_mesh(scene, mesh, &report)?;
        let depth: Vec<f64> = prep
            .state
            .h
            .iter()
            .cloned()
            .filter(|h| *h > numerics.dry_depth)
            .collect();
        let wet: Vec<usize> = (0..prep.mesh.n_cells())
            .filter(|&c| prep.state.h[c] > numerics.dry_depth)
            .collect();
        let ns = NumericsScene {
            thickness: median(depth),
            bed_slope: steepest_slope(&prep.mesh, &prep.bed, &wet),
            cell_size: median(
                wet.iter()
                    .map(|&c| (2.0 * prep.mesh.cell_area[c]).sqrt())
                    .collect(),
            ),
            member: Member::ShallowWater,
            order: numerics.order(),
            limiter: numerics.limiter,
            reference_plane: false,
        };
        numerics_lines(&mut out, &ns);
        return Ok(out);
    }
    let base: Base = prepare_base(scene, mesh, &report)?;
    let setup = setup_two_phase(&base)?;
    let a = &setup.advice;
    let _ = writeln!(out, "model asked: {}", kind.name());
    for l in &setup.log {
        if l.starts_with("release") {
            let _ = writeln!(out, "{l}");
        }
    }
    let _ = writeln!(
        out,
        "drag number βτ/(ρ_sφ) (3.42): {:.3e}\nt_rel = ρ_s/β (5.17): {:.3e} s\nt_crit = 1/γ̇ (5.16a): {:.3e} s\nt_visc (5.16b): {:.3e} s",
        a.drag_number, a.t_rel, a.t_crit, a.t_visc
    );
    let _ = writeln!(out, "simplest valid member: {}", a.member.name());
    for r in &a.reasons {
        let _ = writeln!(out, "  because: {r}");
    }
    for w in &a.warnings {
        let _ = writeln!(out, "  warning: {w}");
    }
    if let Some(w) = &setup.resolution {
        let _ = writeln!(out, "  warning (mesh): {w}");
    }
    let released: Vec<usize> = (0..base.mesh.n_cells())
        .filter(|&c| setup.state.h_m(c) > 0.0)
        .collect();
    let ns = NumericsScene {
        thickness: median(released.iter().map(|&c| setup.state.h_m(c)).collect()),
        bed_slope: steepest_slope(&base.mesh, &base.bed, &released),
        cell_size: median(
            released
                .iter()
                .map(|&c| (2.0 * base.mesh.cell_area[c]).sqrt())
                .collect(),
        ),
        member: setup.member,
        order: base.scene.numerics.order(),
        limiter: base.scene.numerics.limiter,
        reference_plane: base.scene.model.slope_angle != 0.0,
    };
    numerics_lines(&mut out, &ns);
    if kind == ModelKind::Auto {
        let _ = writeln!(out, "`kind = \"auto\"` will run {}", setup.member.name());
    } else if setup.member != a.member {
        let _ = writeln!(
            out,
            "the scene asks for {}; {} is valid for these scales and costs no more",
            setup.member.name(),
            a.member.name()
        );
    } else {
        let _ = writeln!(out, "the scene asks for the simplest valid member");
    }
    Ok(out)
}
