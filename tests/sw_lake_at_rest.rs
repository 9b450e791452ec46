//! Lake at rest over the real Colima DEM (5 m GeoTIFF): a free surface that floods part of
//! the terrain and leaves part dry. After 1000 steps every velocity must be below 1e-10 m/s
//! and the free surface (in wet cells) must not have moved beyond 1e-10 m, at first and
//! second order; volume conserved to 1e-12 relative.
mod common;
use common::*;
use lahar::mesh::{Mesh, MeshSource};
use lahar::raster::Raster;
use lahar::solver::{Order, SwState};

#[test]
#[cfg_attr(not(shared_data), ignore = "needs ../shared/data (set LAHAR_DATA)")]
fn lake_at_rest_over_colima() {
    let dem = Raster::read(&lahar::data::shared_data(
        "colima_dem/colimafinemini_5m_utm13n.tif",
    ))
    .unwrap();
    // 1.5 km × 1.5 km of the flank west of the summit, irregular triangles of ~20 m
    let (x0, y0) = (642_000.0, 2_155_500.0);
    let (m, _) = Mesh::build(&MeshSource::rectangle(x0, y0, 1500.0, 1500.0, 60, 60, 0.25)).unwrap();
    let n = m.n_cells();
    let bed: Vec<f64> = (0..n)
        .map(|c| {
            dem.triangle_average(m.cell_nodes(c).map(|p| m.to_world(p)))
                .unwrap()
        })
        .collect();
    let mut sorted = bed.clone();
    sorted.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let eta0 = sorted[n / 2]; // half the cells wet
    for order in [Order::First, Order::Second] {
        let mut st = SwState::zeros(n);
        for c in 0..n {
            st.h[c] = (eta0 - bed[c]).max(0.0);
        }
        let wet = st.h.iter().filter(|&&h| h > 0.0).count();
        let eta_init: Vec<f64> = (0..n).map(|c| st.h[c] + bed[c]).collect();
        let bcs = walls(&m);
        let mut s = solver(&m, bed.clone(), st, order, bcs);
        let v0 = s.volume();
        for _ in 0..1000 {
            s.step(f64::INFINITY).unwrap();
        }
        let mut umax: f64 = 0.0;
        let mut deta: f64 = 0.0;
        for c in 0..n {
            let v = s.state.velocity(c, 0.0);
            umax = umax.max(v[0].hypot(v[1]));
            if s.state.h[c] > 0.0 || eta_init[c] > bed[c] {
                deta = deta.max((s.state.h[c] + bed[c] - eta_init[c]).abs());
            }
        }
        let dv = (s.volume() - v0).abs() / v0;
        println!(
            "{order:?}: {n} cells ({wet} wet), bed {:.1}–{:.1} m, η0 = {eta0:.2} m, t = {:.2} s after 1000 steps: max |u| = {umax:.2e} m/s, max |Δη| = {deta:.2e} m, volume drift {dv:.1e}",
            sorted[0],
            sorted[n - 1],
            s.time
        );
        assert!(wet > n / 3 && wet < 2 * n / 3);
        assert!(umax < 1e-10, "{order:?}: max velocity {umax:e}");
        assert!(deta < 1e-10, "{order:?}: free surface moved by {deta:e}");
        assert!(dv < 1e-12, "{order:?}: volume drift {dv:e}");
    }
}
