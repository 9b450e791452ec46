//! Fuzzing of every reader of user files, on the stable toolchain (proptest strategies
//! driven by hand for a time budget), plus the committed corpus of malformed inputs.
//!
//! Targets: gmsh files ([`lahar::gmsh::parse_msh`] then [`lahar::mesh::Mesh::build`]), ESRI
//! ASCII grids ([`lahar::raster::asc::parse_asc`], then sampling), GeoTIFF
//! ([`lahar::raster::geotiff::read_geotiff`]), scene files ([`lahar::scene::Scene::from_str`]),
//! hydrograph CSVs ([`lahar::boundary::TimeSeries::read_csv`]) and checkpoints
//! ([`lahar::checkpoint::Checkpoint::parse`]). Inputs are valid seeds with 1–8 random
//! mutations (bit flips, byte sets, insertions of random bytes or of tokens such as `nan`,
//! `-1`, `1e308`, `4294967296`, `$EndNodes`, deletions, truncations, duplications), and
//! sometimes pure random bytes. A panic fails the test and saves the input under
//! `target/fuzz-failures/`.
//!
//! Budget: `LAHAR_FUZZ_SECONDS` per target (default 2 s, so `cargo test` stays quick; CI
//! or a long session may set 60 or more).

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use proptest::collection::vec;
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{Config, TestRunner};

fn budget() -> Duration {
    let s: f64 = std::env::var("LAHAR_FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2.0);
    Duration::from_secs_f64(s.max(0.0))
}

fn manifest() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("lahar_fuzz_{tag}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const TOKENS: &[&str] = &[
    "-1",
    "0",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e-320",
    "4294967296",
    "18446744073709551616",
    "99999999999",
    "$EndNodes",
    "$Elements",
    "$EndElements",
    "$Nodes",
    "$PhysicalNames",
    "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n",
    "$MeshFormat\n2.2 1 8\n",
    "\n",
    " ",
    "\0",
    "NODATA_value",
    "ncols",
    "cellsize -1",
    "[",
    "]]",
    "=",
    "\"",
    "{",
    "[boundary]\n",
    "kind = \"inflow\"",
    "é",
];

#[derive(Debug, Clone)]
enum Mutation {
    Flip { at: usize, bit: u8 },
    Set { at: usize, byte: u8 },
    Insert { at: usize, bytes: Vec<u8> },
    Token { at: usize, token: usize },
    Delete { at: usize, len: usize },
    Truncate { at: usize },
    Duplicate { at: usize, len: usize },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        3 => (any::<usize>(), 0u8..8).prop_map(|(at, bit)| Mutation::Flip { at, bit }),
        2 => (any::<usize>(), any::<u8>()).prop_map(|(at, byte)| Mutation::Set { at, byte }),
        1 => (any::<usize>(), vec(any::<u8>(), 1..16)).prop_map(|(at, bytes)| Mutation::Insert { at, bytes }),
        3 => (any::<usize>(), 0..TOKENS.len()).prop_map(|(at, token)| Mutation::Token { at, token }),
        2 => (any::<usize>(), 1usize..64).prop_map(|(at, len)| Mutation::Delete { at, len }),
        1 => any::<usize>().prop_map(|at| Mutation::Truncate { at }),
        1 => (any::<usize>(), 1usize..256).prop_map(|(at, len)| Mutation::Duplicate { at, len }),
    ]
}

fn apply(mut b: Vec<u8>, muts: &[Mutation]) -> Vec<u8> {
    for m in muts {
        let n = b.len();
        let pos = |at: usize| if n == 0 { 0 } else { at % (n + 1) };
        match m {
            Mutation::Flip { at, bit } if n > 0 => b[at % n] ^= 1 << bit,
            Mutation::Set { at, byte } if n > 0 => b[at % n] = *byte,
            Mutation::Insert { at, bytes } => {
                let p = pos(*at);
                b.splice(p..p, bytes.iter().copied());
            }
            Mutation::Token { at, token } => {
                let p = pos(*at);
                b.splice(p..p, TOKENS[*token].bytes());
            }
            Mutation::Delete { at, len } if n > 0 => {
                let p = at % n;
                b.drain(p..(p + len).min(n));
            }
            Mutation::Truncate { at } => b.truncate(pos(*at)),
            Mutation::Duplicate { at, len } if n > 0 => {
                let p = at % n;
                let piece: Vec<u8> = b[p..(p + len).min(n)].to_vec();
                b.splice(p..p, piece);
            }
            _ => {}
        }
    }
    b
}

fn inputs(seeds: Vec<Vec<u8>>) -> impl Strategy<Value = Vec<u8>> {
    let n = seeds.len();
    prop_oneof![
        9 => (0..n, vec(mutation(), 1..8)).prop_map(move |(k, m)| apply(seeds[k].clone(), &m)),
        1 => vec(any::<u8>(), 0..512),
    ]
}

/// Run `target` on the seeds, then on mutated inputs for the time budget. Returns the
/// number of cases run.
fn fuzz(name: &str, seeds: Vec<Vec<u8>>, target: impl Fn(&[u8])) -> u64 {
    let save = |case: &[u8], k: u64| -> PathBuf {
        let d = manifest().join("target").join("fuzz-failures");
        let _ = std::fs::create_dir_all(&d);
        let p = d.join(format!("{name}-{k}.bin"));
        let _ = std::fs::write(&p, case);
        p
    };
    for (k, s) in seeds.iter().enumerate() {
        if catch_unwind(AssertUnwindSafe(|| target(s))).is_err() {
            panic!(
                "{name}: seed {k} panics (saved to {})",
                save(s, k as u64).display()
            );
        }
    }
    let mut runner = TestRunner::new(Config {
        failure_persistence: None,
        ..Config::default()
    });
    let strategy = inputs(seeds);
    let start = Instant::now();
    let (mut n, mut slowest) = (0u64, Duration::ZERO);
    while start.elapsed() < budget() || n < 50 {
        let case = strategy
            .new_tree(&mut runner)
            .expect("strategy generates")
            .current();
        let t = Instant::now();
        if catch_unwind(AssertUnwindSafe(|| target(&case))).is_err() {
            panic!(
                "{name}: input {n} panics (saved to {})",
                save(&case, n).display()
            );
        }
        slowest = slowest.max(t.elapsed());
        n += 1;
    }
    eprintln!(
        "fuzz {name}: {n} cases in {:.1} s, 0 panics, slowest case {:.1} ms",
        start.elapsed().as_secs_f64(),
        slowest.as_secs_f64() * 1e3
    );
    assert!(
        slowest < Duration::from_secs(20),
        "{name}: a case took {slowest:?}"
    );
    n
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn fuzz_gmsh_reader() {
    let seeds = [
        "square_v22_ascii.msh",
        "square_v22_bin.msh",
        "square_v41_ascii.msh",
        "square_v41_bin.msh",
    ]
    .iter()
    .map(|f| read(&manifest().join("meshes").join(f)))
    .collect();
    fuzz("gmsh", seeds, |b| {
        if let Ok(src) = lahar::gmsh::parse_msh(b, "fuzz.msh") {
            let _ = lahar::mesh::Mesh::build(&src);
        }
    });
}

fn asc_seed(nodata: bool, center: bool) -> Vec<u8> {
    let mut s = format!(
        "ncols 6\nnrows 4\n{} 100.5\n{} 200.0\ncellsize 2.5\n",
        if center { "xllcenter" } else { "xllcorner" },
        if center { "yllcenter" } else { "yllcorner" }
    );
    if nodata {
        s.push_str("NODATA_value -9999\n");
    }
    for r in 0..4 {
        let row: Vec<String> = (0..6)
            .map(|c| {
                if nodata && r == 1 && c == 2 {
                    "-9999".to_string()
                } else {
                    format!("{}", 10.0 + c as f64 * 0.5 - r as f64 * 0.25)
                }
            })
            .collect();
        s.push_str(&row.join(" "));
        s.push('\n');
    }
    s.into_bytes()
}

#[test]
fn fuzz_ascii_grid_reader() {
    let seeds = vec![
        asc_seed(true, false),
        asc_seed(false, true),
        asc_seed(true, true),
    ];
    fuzz("asc", seeds, |b| {
        let text = String::from_utf8_lossy(b);
        if let Ok(r) = lahar::raster::asc::parse_asc("fuzz.asc", &text) {
            let e = r.extent();
            let (cx, cy) = (0.5 * (e[0] + e[2]), 0.5 * (e[1] + e[3]));
            let _ = r.bilinear(cx, cy);
            let _ = r.triangle_average([[e[0], e[1]], [e[2], e[1]], [cx, e[3]]]);
            let _ = r.min_max();
            let _ = r.nodata_count();
        }
    });
}

/// A small georeferenced float32 GeoTIFF (strips; `deflate` compressed or not).
fn tif_seed(deflate: bool) -> Vec<u8> {
    use tiff::encoder::compression::DeflateLevel;
    use tiff::encoder::{colortype::Gray32Float, Compression, TiffEncoder};
    use tiff::tags::Tag;
    let (w, h) = (5u32, 3u32);
    let data: Vec<f32> = (0..w * h).map(|k| 100.0 + k as f32 * 0.5).collect();
    let mut buf = std::io::Cursor::new(Vec::new());
    {
        let mut enc = TiffEncoder::new(&mut buf).unwrap();
        if deflate {
            enc = enc.with_compression(Compression::Deflate(DeflateLevel::Fast));
        }
        let keys: [u16; 16] = [1, 1, 0, 3, 1024, 0, 1, 1, 1025, 0, 1, 1, 3072, 0, 1, 32613];
        let mut img = enc.new_image::<Gray32Float>(w, h).unwrap();
        let d = img.encoder();
        d.write_tag(Tag::ModelPixelScaleTag, &[2.0f64, 2.0, 0.0][..])
            .unwrap();
        d.write_tag(
            Tag::ModelTiepointTag,
            &[0.0f64, 0.0, 0.0, 500.0, 900.0, 0.0][..],
        )
        .unwrap();
        d.write_tag(Tag::GeoKeyDirectoryTag, &keys[..]).unwrap();
        d.write_tag(Tag::GdalNodata, "-9999").unwrap();
        img.write_data(&data).unwrap();
    }
    buf.into_inner()
}

#[test]
fn fuzz_geotiff_reader() {
    let seeds = vec![tif_seed(false), tif_seed(true)];
    for s in &seeds {
        let d = scratch("tifseed");
        let p = d.join("seed.tif");
        std::fs::write(&p, s).unwrap();
        let r = lahar::raster::geotiff::read_geotiff(&p).unwrap();
        assert_eq!((r.ncols, r.nrows), (5, 3));
        let _ = std::fs::remove_dir_all(&d);
    }
    let d = scratch("tif");
    let p = d.join("fuzz.tif");
    fuzz("geotiff", seeds, |b| {
        std::fs::write(&p, b).unwrap();
        if let Ok(r) = lahar::raster::geotiff::read_geotiff(&p) {
            let e = r.extent();
            let _ = r.bilinear(0.5 * (e[0] + e[2]), 0.5 * (e[1] + e[3]));
            let _ = r.min_max();
        }
    });
    let _ = std::fs::remove_dir_all(&d);
}

const SCENE_SEEDS: &[&str] = &[
    r#"name = "a"
crs = "EPSG:32613"
[mesh]
file = "m.msh"
[topography]
file = "dem.asc"
[model]
kind = "shallow-water"
gravity = 9.81
[numerics]
flux = "hllc"
order = 2
cfl = 0.8
limiter = "barth-jespersen"
dry_depth = 1e-5
threads = 1
[friction]
manning = { raster = "n.asc" }
[initial]
eta = { polygons = [ { points = [[0, 0], [1, 0], [1, 1]], value = 2.0 } ], default = 0.0 }
u = 0.1
[boundary]
west = { kind = "inflow", file = "q.csv" }
east = "open"
north = { kind = "stage", value = 1.5 }
south = "wall"
[time]
end = 10.0
max_dt = 0.5
[output]
dir = "out"
interval = 1.0
gauges = [ { name = "g1", x = 1.0, y = 2.0 } ]
gauge_interval = 0.1
vtk = false
netcdf = true
map_resolution = 2.0
arrival_threshold = 0.05
[checkpoint]
interval = 5.0
wall_minutes = 10
"#,
    "name = \"b\"\n[mesh]\nfile = \"m.msh\"\n[topography]\nelevation = 0.0\n[initial]\ndepth = 1.0\n[time]\nend = 1.0\n",
    "name = \"c\"\n[mesh]\nfile = \"m.msh\"\n[topography]\nfrom_mesh_nodes = true\n[initial]\ndepth = { raster = \"d.tif\" }\n[boundary]\nin = { kind = \"inflow\", discharge = 3.0 }\n[time]\nend = 2.0\n",
];

#[test]
fn fuzz_scene_parser() {
    let seeds = SCENE_SEEDS.iter().map(|s| s.as_bytes().to_vec()).collect();
    fuzz("scene", seeds, |b| {
        let text = String::from_utf8_lossy(b);
        let _ = lahar::scene::Scene::from_str(&text, Path::new("/fuzz/scene.toml"));
    });
}

#[test]
fn fuzz_hydrograph_csv_reader() {
    let seeds = vec![
        b"time,discharge\n0,0.5\n5,2.0\n10,1.0\n".to_vec(),
        b"# stage\n0;1.5\n3600;2.25\n".to_vec(),
    ];
    let d = scratch("csv");
    let p = d.join("fuzz.csv");
    fuzz("hydrograph", seeds, |b| {
        std::fs::write(&p, b).unwrap();
        if let Ok(s) = lahar::boundary::TimeSeries::read_csv(&p) {
            let _ = s.at(0.5 * (s.t[0] + s.t[s.t.len() - 1]));
        }
    });
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn fuzz_checkpoint_reader() {
    let d = scratch("ckpt");
    let mut c = lahar::checkpoint::Checkpoint::new();
    c.put_f64("state/h", &[1.0, 2.0, f64::NAN]);
    c.put_count("solver/steps", 7);
    let p = d.join("seed.ckpt");
    c.write(&p).unwrap();
    let seeds = vec![read(&p)];
    fuzz("checkpoint", seeds, |b| {
        if let Ok(c) = lahar::checkpoint::Checkpoint::parse(b, Path::new("fuzz.ckpt")) {
            let _ = c.f64s("state/h", Some(3));
        }
    });
    let _ = std::fs::remove_dir_all(&d);
}

/// Every file of `tests/corpus/` is malformed: each must give an error (no panic, no
/// success) whose message names the file.
#[test]
fn corpus_of_malformed_inputs_gives_clean_errors() {
    let root = manifest().join("tests").join("corpus");
    let mut counts = std::collections::BTreeMap::new();
    for kind in ["mesh", "raster", "scene", "series"] {
        let dir = root.join(kind);
        let mut names: Vec<PathBuf> = std::fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.is_file() && p.file_name().is_some_and(|n| n != "README.md"))
            .collect();
        names.sort();
        for p in &names {
            let fname = p.file_name().unwrap().to_string_lossy().into_owned();
            let r = catch_unwind(AssertUnwindSafe(|| -> Result<(), String> {
                match kind {
                    "mesh" => lahar::gmsh::load_mesh(p)
                        .map(|_| ())
                        .map_err(|e| e.to_string()),
                    "raster" => lahar::raster::Raster::read(p)
                        .map(|_| ())
                        .map_err(|e| e.to_string()),
                    "scene" => lahar::scene::Scene::read(p)
                        .map(|_| ())
                        .map_err(|e| e.to_string()),
                    _ => lahar::boundary::TimeSeries::read_csv(p)
                        .map(|_| ())
                        .map_err(|e| e.to_string()),
                }
            }));
            let msg = match r {
                Err(_) => panic!("{}: the reader panicked", p.display()),
                Ok(Ok(())) => panic!("{}: malformed input was accepted", p.display()),
                Ok(Err(m)) => m,
            };
            assert!(
                msg.contains(&fname),
                "{}: message does not name the file: {msg}",
                p.display()
            );
            eprintln!("{kind}/{fname}: {}", msg.lines().next().unwrap_or(""));
        }
        counts.insert(kind, names.len());
    }
    let total: usize = counts.values().sum();
    eprintln!("corpus: {counts:?}, {total} files, all clean errors");
    assert!(total >= 30, "{counts:?}");
    assert!(
        counts["mesh"] >= 10 && counts["raster"] >= 8 && counts["scene"] >= 8,
        "{counts:?}"
    );
}
