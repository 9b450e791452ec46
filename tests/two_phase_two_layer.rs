//! φ ≡ 1, tan δ = 0: two-layer dam breaks in the channel against an independent 1D reference,
//! and the equal-density case against Stoker.
//!
//! Channel [0, 100] × [0, 4] m, walls, dam at x = 50 m, t = 3 s. Lower layer (density ρ₁,
//! the `two-layer` member's grains) and upper layer (ρ₂ = r ρ₁): interface 0.5 m / surface
//! 1.0 m on the left, 0.1 m / 0.2 m on the right.
//!
//! The reference is a different scheme on a fine 1D grid (12800 cells on [30, 70] m, Δx =
//! 1/320 m; no wave reaches x = 30 or 70 m by t = 3 s): a second-order path-conservative Rusanov scheme (Castro & Fernández-Nieto's PVM of
//! degree 0 with segment paths, MUSCL-minmod on the conserved variables, Heun in time) for
//! the 1D two-layer system with the coupling products −g r h₁ ∂ₓh₂ and −g h₂ ∂ₓh₁
//! discretised as B(q̄)Δq at interfaces and B(qᵢ)(qᵢ⁺ − qᵢ⁻) inside cells, with the safe bound
//! s = max|u_k| + √(g(h₁ + h₂)). The 2D solver is first-order HLL with hydrostatic
//! reconstruction per layer: nothing is shared.
//!
//! Tolerances: the L1 errors of h₁ and h₂ must decrease at every refinement
//! (channel_1 → 0.5 → 0.25), with observed order ≥ 0.4 on the finest pair (discontinuous
//! solutions, first-order scheme); the reference itself must agree with a half-resolution
//! copy of it to 1/3 of the finest 2D error (so it is a reference; at r = 0.9 the slow
//! internal wave is smeared by the Rusanov viscosity and the reference converges at order
//! ≈ 0.35 only, hence the fine grid);
//! masses to 1e-12.
//! Equal densities: L1(h₁ + h₂ − Stoker) ≤ 1.5 × the shallow-water member's L1 on each mesh.
mod common;
use common::*;
use lahar::closures::ClosureParams;
use lahar::exact::riemann::dam_break;
use lahar::mesh::Mesh;
use lahar::solver::two_phase::*;
use lahar::solver::{Order, SwState};

const G: f64 = 9.81;
const T: f64 = 3.0;
const RHO1: f64 = 2000.0;

fn initial(x: f64) -> (f64, f64) {
    if x < 50.0 {
        (0.5, 0.5)
    } else {
        (0.1, 0.1)
    }
}

/// The reference domain: no wave reaches its ends by t = 3 s (fastest signal ≈ 4.5 m/s).
const REF_A: f64 = 30.0;
const REF_B: f64 = 70.0;

/// 1D reference: returns (h1, h2) cell values on `n` cells of [REF_A, REF_B] (walls).
fn reference(r: f64, n: usize) -> (Vec<f64>, Vec<f64>) {
    let dx = (REF_B - REF_A) / n as f64;
    let mut q: Vec<[f64; 4]> = (0..n)
        .map(|i| {
            let (a, b) = initial(REF_A + (i as f64 + 0.5) * dx);
            [a, 0.0, b, 0.0]
        })
        .collect();
    let flux = |s: &[f64; 4]| {
        let (u1, u2) = (vel(s[0], s[1]), vel(s[2], s[3]));
        [
            s[1],
            s[1] * u1 + 0.5 * G * s[0] * s[0],
            s[3],
            s[3] * u2 + 0.5 * G * s[2] * s[2],
        ]
    };
    // B(q) Δq: non-conservative coupling products
    let bdq = |s: &[f64; 4], d: &[f64; 4]| [0.0, G * r * s[0] * d[2], 0.0, G * s[2] * d[0]];
    let minmod = |a: f64, b: f64| {
        if a * b <= 0.0 {
            0.0
        } else if a.abs() < b.abs() {
            a
        } else {
            b
        }
    };
    // ext[j] = cell j − 2 with two wall ghosts each side; slope[j] for ext cells 1..=n+2
    let mut ext = vec![[0.0; 4]; n + 4];
    let mut slope = vec![[0.0; 4]; n + 4];
    let mut residual = |q: &[[f64; 4]], res: &mut [[f64; 4]]| -> f64 {
        let n = q.len();
        ext[2..n + 2].copy_from_slice(q);
        for g in 0..2 {
            let (l, r) = (q[1 - g], q[n - 2 + g]);
            ext[g] = [l[0], -l[1], l[2], -l[3]];
            ext[n + 3 - g] = [r[0], -r[1], r[2], -r[3]];
        }
        for j in 1..n + 3 {
            for k in 0..4 {
                slope[j][k] = minmod(ext[j][k] - ext[j - 1][k], ext[j + 1][k] - ext[j][k]);
            }
        }
        let mut smax: f64 = 0.0;
        for r in res.iter_mut() {
            *r = [0.0; 4];
        }
        // interface between ext j and j + 1 (cells j − 2 and j − 1)
        for j in 1..n + 2 {
            let (a, b) = (ext[j], ext[j + 1]);
            let (sa, sb) = (slope[j], slope[j + 1]);
            let mut ql = [0.0; 4];
            let mut qr = [0.0; 4];
            for k in 0..4 {
                ql[k] = a[k] + 0.5 * sa[k];
                qr[k] = b[k] - 0.5 * sb[k];
            }
            let s = speed(&ql).max(speed(&qr));
            smax = smax.max(s);
            let (fl, fr) = (flux(&ql), flux(&qr));
            let mut d = [0.0; 4];
            let mut mean = [0.0; 4];
            for k in 0..4 {
                d[k] = qr[k] - ql[k];
                mean[k] = 0.5 * (ql[k] + qr[k]);
            }
            let bd = bdq(&mean, &d);
            for k in 0..4 {
                let centred = 0.5 * (fr[k] - fl[k] + bd[k]);
                if j >= 2 {
                    res[j - 2][k] -= (centred - 0.5 * s * d[k]) / dx; // left cell
                }
                if j + 1 < n + 2 {
                    res[j - 1][k] -= (centred + 0.5 * s * d[k]) / dx; // right cell
                }
            }
        }
        // in-cell terms of the reconstruction
        for i in 0..n {
            let c = q[i];
            let s = slope[i + 2];
            let mut qm = [0.0; 4];
            let mut qp = [0.0; 4];
            for k in 0..4 {
                qm[k] = c[k] - 0.5 * s[k];
                qp[k] = c[k] + 0.5 * s[k];
            }
            let (fm, fp) = (flux(&qm), flux(&qp));
            let bd = bdq(&c, &s);
            for k in 0..4 {
                res[i][k] -= (fp[k] - fm[k] + bd[k]) / dx;
            }
        }
        smax
    };
    let mut res = vec![[0.0; 4]; n];
    let mut res2 = vec![[0.0; 4]; n];
    let mut t = 0.0;
    while t < T {
        let s = residual(&q, &mut res);
        let dt = (0.45 * dx / s).min(T - t);
        let q1: Vec<[f64; 4]> = q
            .iter()
            .zip(&res)
            .map(|(a, r)| {
                [
                    a[0] + dt * r[0],
                    a[1] + dt * r[1],
                    a[2] + dt * r[2],
                    a[3] + dt * r[3],
                ]
            })
            .collect();
        residual(&q1, &mut res2);
        for i in 0..n {
            for k in 0..4 {
                q[i][k] = 0.5 * (q[i][k] + q1[i][k] + dt * res2[i][k]);
            }
        }
        t += dt;
    }
    (
        q.iter().map(|s| s[0]).collect(),
        q.iter().map(|s| s[2]).collect(),
    )
}

fn vel(h: f64, q: f64) -> f64 {
    if h > 1e-12 {
        q / h
    } else {
        0.0
    }
}

fn speed(s: &[f64; 4]) -> f64 {
    vel(s[0], s[1]).abs().max(vel(s[2], s[3]).abs()) + (G * (s[0] + s[2]).max(0.0)).sqrt()
}

/// Piecewise-linear sample of reference cell values (constant initial states outside).
fn sample(v: &[f64], x: f64) -> f64 {
    let dx = (REF_B - REF_A) / v.len() as f64;
    let s = ((x - REF_A) / dx - 0.5).clamp(0.0, (v.len() - 1) as f64);
    let i = (s.floor() as usize).min(v.len() - 2);
    let w = s - i as f64;
    v[i] * (1.0 - w) + v[i + 1] * w
}

fn solve_2d<'m>(m: &'m Mesh, r: f64) -> TwoPhaseSolver<'m> {
    let n = m.n_cells();
    let mut st = TwoPhaseState::zeros(n);
    for c in 0..n {
        let (a, b) = initial(m.centroid_world(c)[0]);
        st.set(c, 1.0, a, b, [0.0; 2], [0.0; 2], [0.0; 2]);
    }
    let params = TwoPhaseParams {
        member: Member::TwoLayer,
        closures: ClosureParams {
            rho_s: RHO1,
            rho_f: r * RHO1,
            ..Default::default()
        },
        coulomb: false,
        ..Default::default()
    };
    let statics = TwoPhaseStatics::uniform(m, vec![0.0; n], 0.0);
    let mut s = TwoPhaseSolver::new(m, statics, params, TwoPhaseOptions::default(), st).unwrap();
    let (s0, f0) = (s.solid_volume(), s.fluid_volume());
    while s.time < T {
        s.step(T - s.time).unwrap_or_else(|e| panic!("{e}"));
        if T - s.time < 1e-12 {
            break;
        }
    }
    let ds = (s.solid_volume() - s0).abs() / s0;
    let df = (s.fluid_volume() - f0).abs() / f0;
    assert!(ds < 1e-12 && df < 1e-12, "volume drift {ds:e} {df:e}");
    s
}

const MESHES: [&str; 3] = ["channel_1.msh", "channel_0.5.msh", "channel_0.25.msh"];

fn ratio_case(r: f64) {
    let (h1, h2) = reference(r, 12800);
    let (c1, c2) = reference(r, 6400);
    let self_err = (0..400)
        .map(|k| {
            let x = 30.0 + 0.1 * k as f64;
            (sample(&h1, x) - sample(&c1, x)).abs() + (sample(&h2, x) - sample(&c2, x)).abs()
        })
        .sum::<f64>()
        * 0.1
        / 100.0;
    let mut e1 = vec![];
    let mut e2 = vec![];
    for name in MESHES {
        let m = shipped_mesh(name);
        let s = solve_2d(&m, r);
        let x = |c: usize| m.centroid_world(c)[0];
        let a = l1(&m, |c| s.state.sol[c] - sample(&h1, x(c)));
        let b = l1(&m, |c| s.state.hf[c] - sample(&h2, x(c)));
        println!(
            "r = {r}: {name}: {} cells, {} steps, L1(h1) = {a:.4e} m, L1(h2) = {b:.4e} m",
            m.n_cells(),
            s.steps
        );
        e1.push(a);
        e2.push(b);
    }
    let (o1, o2) = (orders(&e1), orders(&e2));
    println!("r = {r}: observed orders h1 {o1:.3?}, h2 {o2:.3?}; reference 12800 vs 6400 cells L1(h1+h2 diff) = {self_err:.2e} m");
    for e in [&e1, &e2] {
        for w in e.windows(2) {
            assert!(w[1] < w[0], "r = {r}: errors {e:?}");
        }
    }
    assert!(o1[1] >= 0.4 && o2[1] >= 0.4, "orders {o1:?} {o2:?}");
    assert!(
        self_err < e1[2].min(e2[2]) / 3.0,
        "reference not converged: {self_err:e}"
    );
}

#[test]
fn two_layer_dam_break_ratio_0_5() {
    ratio_case(0.5);
}

#[test]
fn two_layer_dam_break_ratio_0_9() {
    ratio_case(0.9);
}

#[test]
fn equal_density_total_depth_is_stoker() {
    for name in MESHES {
        let m = shipped_mesh(name);
        let n = m.n_cells();
        let s = solve_2d(&m, 1.0);
        let mut sw_state = SwState::zeros(n);
        for c in 0..n {
            let (a, b) = initial(m.centroid_world(c)[0]);
            sw_state.h[c] = a + b;
        }
        let mut sw = solver(&m, vec![0.0; n], sw_state, Order::First, walls(&m));
        run_to(&mut sw, T);
        let exact = |c: usize| dam_break(1.0, 0.2, G, 50.0, m.centroid_world(c)[0], T).h;
        let e_tp = l1(&m, |c| s.state.sol[c] + s.state.hf[c] - exact(c));
        let e_sw = l1(&m, |c| sw.state.h[c] - exact(c));
        println!("r = 1: {name}: L1(h1 + h2 − Stoker) = {e_tp:.4e} m, shallow water {e_sw:.4e} m (ratio {:.3})", e_tp / e_sw);
        assert!(e_tp <= 1.5 * e_sw);
    }
}
