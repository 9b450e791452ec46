//! Thacker's planar oscillation in a paraboloid (moving wet/dry shoreline; SWASHES values
//! a = 1 m, h0 = 0.1 m, η = 0.5 m, L = 4 m): depth and velocity errors after one period at
//! three resolutions must decrease; volume conserved to 1e-12 relative.
mod common;
use common::*;
use lahar::exact::thacker::ThackerPlanar;
use lahar::solver::Order;

fn run(order: Order) {
    let th = ThackerPlanar::default();
    let period = th.period();
    let mut eh = Vec::new();
    let mut eu = Vec::new();
    for name in ["thacker_0.1.msh", "thacker_0.05.msh", "thacker_0.025.msh"] {
        let m = shipped_mesh(name);
        let n = m.n_cells();
        let (bed, st) = thacker_initial(&m, &th);
        let bcs = walls(&m);
        let mut s = solver(&m, bed, st, order, bcs);
        let v0 = s.volume();
        run_to(&mut s, period);
        let dv = (s.volume() - v0).abs() / v0;
        assert!(dv < 1e-12, "{name}: volume drift {dv:e}");
        let e_h = l1(&m, |c| {
            let p = m.centroid_world(c);
            s.state.h[c] - th.depth(p[0], p[1], period)
        });
        // velocity error in cells wet in both (exact depth > 1 mm and computed > 1 mm)
        let mut num = 0.0;
        let mut area = 0.0;
        for c in 0..n {
            let p = m.centroid_world(c);
            if th.depth(p[0], p[1], period) > 1e-3 && s.state.h[c] > 1e-3 {
                let ex = th.velocity(p[0], p[1], period);
                let v = s.state.velocity(c, 1e-6);
                num += m.cell_area[c] * (v[0] - ex[0]).hypot(v[1] - ex[1]);
                area += m.cell_area[c];
            }
        }
        let e_u = num / area;
        println!("{order:?} {name}: {n} cells, {} steps, L1(h) = {e_h:.4e} m, L1(|u|) wet = {e_u:.4e} m/s, volume drift {dv:.1e}", s.steps);
        eh.push(e_h);
        eu.push(e_u);
    }
    println!(
        "{order:?}: observed orders depth {:.3?}, velocity {:.3?}",
        orders(&eh),
        orders(&eu)
    );
    for w in eh.windows(2) {
        assert!(w[1] < w[0], "depth error did not decrease: {eh:?}");
    }
    for w in eu.windows(2) {
        assert!(w[1] < w[0], "velocity error did not decrease: {eu:?}");
    }
}

#[test]
fn thacker_first_order() {
    run(Order::First);
}
#[test]
fn thacker_second_order() {
    run(Order::Second);
}
