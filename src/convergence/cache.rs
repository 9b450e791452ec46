//! Cache of finished runs, so that adding a mesh to a study does not rerun the others.
//!
//! Key: a 64-bit FNV-1a hash (stable across platforms and Rust versions; not cryptographic)
//! of a format tag, the lahar version, the mesh (the bytes of the mesh file, plus the number of
//! uniform refinements applied to it) and the scene (the bytes of the scene file and of every
//! input file it names: DEM, raster fields, boundary time series). File name:
//! `<cache>/<key as 16 hex digits>.run`.
//!
//! File format (little endian): the magic `LAHARCV1`, the key (u64), `n_cells` (u64),
//! `steps` (u64), `end_time`, `wall_seconds`, `mass_error` (f64), five arrays of `n_cells`
//! f64 (initial, final and maximum depth, maximum speed, arrival time), the number of gauges
//! (u64) and per gauge: name length (u64) and UTF-8 bytes, x, y (f64), the number of records
//! (u64) and the time, depth and speed arrays. Files are written to a temporary name and
//! renamed. A file that cannot be read back (truncated, wrong magic or key) is reported as a
//! [`CacheError`] naming it; the study then reruns that mesh.

use std::io::Write;
use std::path::{Path, PathBuf};

use thiserror::Error;

use super::quantities::{GaugeSeries, RunRecord};

const MAGIC: &[u8; 8] = b"LAHARCV1";

/// 64-bit FNV-1a hasher.
#[derive(Debug, Clone)]
pub struct Fnv64(u64);

impl Default for Fnv64 {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv64 {
    /// Feed bytes.
    pub fn bytes(&mut self, b: &[u8]) -> &mut Self {
        for &x in b {
            self.0 ^= x as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
        self
    }
    /// Feed a length-prefixed string (so that concatenations cannot collide).
    pub fn field(&mut self, b: &[u8]) -> &mut Self {
        self.bytes(&(b.len() as u64).to_le_bytes()).bytes(b)
    }
    /// The hash.
    pub fn finish(&self) -> u64 {
        self.0
    }
}

/// Error reading or writing a cache file.
#[derive(Debug, Error)]
pub enum CacheError {
    /// File-system error.
    #[error("{path}: {action}: {source}")]
    Io {
        /// the cache file
        path: String,
        /// what was being done
        action: &'static str,
        /// cause
        source: std::io::Error,
    },
    /// The file is not a valid cache file for this key.
    #[error("{path}: not a valid run cache file ({what} at byte {at}); the run is redone")]
    Invalid {
        /// the cache file
        path: String,
        /// what was expected
        what: String,
        /// byte offset
        at: usize,
    },
}

/// Path of the cache file of `key` in `dir`.
pub fn cache_path(dir: &Path, key: u64) -> PathBuf {
    dir.join(format!("{key:016x}.run"))
}

/// Write a record (atomically).
pub fn write(dir: &Path, key: u64, rec: &RunRecord) -> Result<PathBuf, CacheError> {
    let path = cache_path(dir, key);
    let p = path.display().to_string();
    let io = |action| {
        let p = p.clone();
        move |source| CacheError::Io {
            path: p,
            action,
            source,
        }
    };
    std::fs::create_dir_all(dir).map_err(io("creating the cache folder"))?;
    let mut b: Vec<u8> = Vec::with_capacity(48 + 40 * rec.n_cells);
    b.extend_from_slice(MAGIC);
    let u = |b: &mut Vec<u8>, v: u64| b.extend_from_slice(&v.to_le_bytes());
    let f = |b: &mut Vec<u8>, v: f64| b.extend_from_slice(&v.to_le_bytes());
    u(&mut b, key);
    u(&mut b, rec.n_cells as u64);
    u(&mut b, rec.steps);
    f(&mut b, rec.end_time);
    f(&mut b, rec.wall_seconds);
    f(&mut b, rec.mass_error);
    for a in [
        &rec.initial_depth,
        &rec.final_depth,
        &rec.max_depth,
        &rec.max_speed,
        &rec.arrival_time,
    ] {
        assert_eq!(
            a.len(),
            rec.n_cells,
            "record arrays must have n_cells values"
        );
        for &v in a.iter() {
            f(&mut b, v);
        }
    }
    u(&mut b, rec.gauges.len() as u64);
    for g in &rec.gauges {
        u(&mut b, g.name.len() as u64);
        b.extend_from_slice(g.name.as_bytes());
        f(&mut b, g.x);
        f(&mut b, g.y);
        u(&mut b, g.time.len() as u64);
        for a in [&g.time, &g.depth, &g.speed] {
            for &v in a.iter() {
                f(&mut b, v);
            }
        }
    }
    let tmp = dir.join(format!(".{key:016x}.run.tmp"));
    let mut file = std::fs::File::create(&tmp).map_err(io("creating"))?;
    file.write_all(&b).map_err(io("writing"))?;
    file.sync_all().map_err(io("writing"))?;
    drop(file);
    std::fs::rename(&tmp, &path).map_err(io("renaming the temporary file"))?;
    Ok(path)
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
    path: &'a str,
}

impl Reader<'_> {
    fn bad(&self, what: impl Into<String>) -> CacheError {
        CacheError::Invalid {
            path: self.path.to_string(),
            what: what.into(),
            at: self.at,
        }
    }
    fn take(&mut self, n: usize, what: &str) -> Result<&[u8], CacheError> {
        if self.b.len() - self.at < n {
            return Err(self.bad(format!("truncated: expected {what}")));
        }
        let s = &self.b[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }
    fn u(&mut self, what: &str) -> Result<u64, CacheError> {
        let s = self.take(8, what)?;
        Ok(u64::from_le_bytes(s.try_into().expect("8 bytes")))
    }
    fn f(&mut self, what: &str) -> Result<f64, CacheError> {
        Ok(f64::from_bits(self.u(what)?))
    }
    fn len(&mut self, what: &str, item_bytes: usize) -> Result<usize, CacheError> {
        let n = self.u(what)?;
        let left = (self.b.len() - self.at) as u64;
        if n.saturating_mul(item_bytes as u64) > left {
            return Err(self.bad(format!("truncated: {what} = {n} exceeds the file")));
        }
        Ok(n as usize)
    }
    fn arr(&mut self, n: usize, what: &str) -> Result<Vec<f64>, CacheError> {
        let s = self.take(8 * n, what)?;
        Ok(s.chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect())
    }
}

/// Read the record of `key` from `dir`: `Ok(None)` if there is no such file.
pub fn read(dir: &Path, key: u64) -> Result<Option<RunRecord>, CacheError> {
    let path = cache_path(dir, key);
    let p = path.display().to_string();
    let b = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(source) => {
            return Err(CacheError::Io {
                path: p,
                action: "reading",
                source,
            })
        }
    };
    let mut r = Reader {
        b: &b,
        at: 0,
        path: &p,
    };
    if r.take(8, "the magic LAHARCV1")? != MAGIC {
        r.at = 0;
        return Err(r.bad("the magic LAHARCV1"));
    }
    let k = r.u("the key")?;
    if k != key {
        return Err(r.bad(format!("key {key:016x}, found {k:016x}")));
    }
    let n = r.len("n_cells", 40)?;
    let steps = r.u("steps")?;
    let end_time = r.f("end_time")?;
    let wall_seconds = r.f("wall_seconds")?;
    let mass_error = r.f("mass_error")?;
    let initial_depth = r.arr(n, "initial depths")?;
    let final_depth = r.arr(n, "final depths")?;
    let max_depth = r.arr(n, "maximum depths")?;
    let max_speed = r.arr(n, "maximum speeds")?;
    let arrival_time = r.arr(n, "arrival times")?;
    let ng = r.len("number of gauges", 40)?;
    let mut gauges = Vec::with_capacity(ng);
    for _ in 0..ng {
        let len = r.len("gauge name length", 1)?;
        let name = String::from_utf8(r.take(len, "gauge name")?.to_vec())
            .map_err(|_| r.bad("a UTF-8 gauge name"))?;
        let x = r.f("gauge x")?;
        let y = r.f("gauge y")?;
        let m = r.len("number of gauge records", 24)?;
        let time = r.arr(m, "gauge times")?;
        let depth = r.arr(m, "gauge depths")?;
        let speed = r.arr(m, "gauge speeds")?;
        gauges.push(GaugeSeries {
            name,
            x,
            y,
            time,
            depth,
            speed,
        });
    }
    if r.at != b.len() {
        return Err(r.bad("the end of the file"));
    }
    Ok(Some(RunRecord {
        n_cells: n,
        steps,
        end_time,
        wall_seconds,
        mass_error,
        initial_depth,
        final_depth,
        max_depth,
        max_speed,
        arrival_time,
        gauges,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> RunRecord {
        RunRecord {
            n_cells: 3,
            steps: 17,
            end_time: 6.0,
            wall_seconds: 0.5,
            mass_error: -1e-15,
            initial_depth: vec![1.0, 0.5, 0.0],
            final_depth: vec![0.7, 0.6, 0.2],
            max_depth: vec![1.0, 0.8, 0.3],
            max_speed: vec![0.0, 1.5, 2.5],
            arrival_time: vec![0.0, 0.0, f64::NAN],
            gauges: vec![GaugeSeries {
                name: "mid ü".into(),
                x: 1.0,
                y: 2.0,
                time: vec![0.0, 0.5],
                depth: vec![0.1, 0.2],
                speed: vec![0.0, 1.0],
            }],
        }
    }

    #[test]
    fn round_trip_and_corruption_is_named() {
        let dir = std::env::temp_dir().join(format!("lahar_cache_test_{}", std::process::id()));
        let rec = sample();
        let path = write(&dir, 0xabc, &rec).unwrap();
        let back = read(&dir, 0xabc).unwrap().unwrap();
        assert!(back.arrival_time[2].is_nan());
        assert_eq!(back.gauges, rec.gauges);
        assert_eq!(back.final_depth, rec.final_depth);
        assert_eq!(back.steps, 17);
        assert!(read(&dir, 0xabd).unwrap().is_none());
        // truncate: an error naming the file
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - 5]).unwrap();
        let e = read(&dir, 0xabc).unwrap_err().to_string();
        assert!(
            e.contains(&path.display().to_string()) && e.contains("truncated"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn fnv_reference_values() {
        // published FNV-1a 64 test vectors
        assert_eq!(Fnv64::default().bytes(b"").finish(), 0xcbf29ce484222325);
        assert_eq!(Fnv64::default().bytes(b"a").finish(), 0xaf63dc4c8601ec8c);
        assert_eq!(
            Fnv64::default().bytes(b"foobar").finish(),
            0x85944171f73967e8
        );
    }
}
