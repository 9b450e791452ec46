//! `lahar advise SCENE`: read a scene as `lahar run` would (mesh, bed, material, initial
//! mixture and releases; no output is touched), compute its dimensionless numbers (drag
//! number (3.42), t_rel (5.17), t_crit, t_visc (5.16), §5.4) and say which member of the
//! hierarchy is the simplest valid one for it, and why.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Result;

use super::two_phase::setup_two_phase;
use super::{prepare_base, Base};
use crate::gmsh::load_mesh;
use crate::scene::{ModelKind, Scene};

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
            "model asked: shallow-water. The scene has no mixture layer (φ ≡ 0, paper §4.6): shallow water is the simplest valid member; nothing to advise on the two-phase side."
        );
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
