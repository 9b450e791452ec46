//! Checkpoints: the full state of a run in one self-checking binary file, written
//! atomically, so that `lahar run SCENE --resume` continues a stopped run bit for bit.
//!
//! A [`Checkpoint`] is a list of named arrays (`f64` or `u64`); the run driver decides what
//! goes in (solver state, clocks, mass-balance accumulators, maximum maps, the number of
//! records each output file held). The file layout (all little-endian):
//!
//! ```text
//!   "LAHARCK1"                      8-byte magic
//!   u32 format version (1)
//!   u64 number of entries
//!   per entry: u16 name length, name (UTF-8), u8 kind (0 = f64, 1 = u64), u64 length, data
//!   u64 FNV-1a hash of every byte above
//!   "LAHAREND"                      8-byte end marker
//! ```
//!
//! A file that is cut short, has a wrong hash or a wrong marker is *invalid* and is skipped
//! by [`CheckpointSet::newest_valid`]. Files are written to `<file>.tmp`, synced, renamed over
//! the target, and the folder is synced, so a crash (even SIGKILL) leaves either the old
//! or the new checkpoint, never a half-written one. A [`CheckpointSet`] keeps the last two.

use std::collections::BTreeMap;
use std::fs::{self, File};
use std::io::{BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use thiserror::Error;

const MAGIC: &[u8; 8] = b"LAHARCK1";
const END: &[u8; 8] = b"LAHAREND";
const VERSION: u32 = 1;
/// How many checkpoints a [`CheckpointSet`] keeps.
pub const KEEP: usize = 2;

/// Why a checkpoint could not be written or read.
#[derive(Debug, Error)]
pub enum CheckpointError {
    /// Operating-system I/O failure.
    #[error("{path}: cannot {action}: {source}")]
    Io {
        /// file
        path: String,
        /// what was being done
        action: &'static str,
        /// OS error
        source: std::io::Error,
    },
    /// The file is not a complete, intact checkpoint.
    #[error("{path}: not a valid lahar checkpoint: {msg}")]
    Invalid {
        /// file
        path: String,
        /// what is wrong
        msg: String,
    },
    /// An entry the reader needs is missing or has the wrong kind or length.
    #[error("{path}: checkpoint entry `{name}`: {msg}")]
    Entry {
        /// file
        path: String,
        /// entry name
        name: String,
        /// what is wrong
        msg: String,
    },
}

/// One named array of a checkpoint.
#[derive(Debug, Clone, PartialEq)]
pub enum Entry {
    /// floating-point values (stored bit for bit, NaN included)
    F64(Vec<f64>),
    /// counters
    U64(Vec<u64>),
}

/// The contents of a checkpoint: named arrays, plus the path it was read from (if any).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Checkpoint {
    /// entries by name
    pub entries: BTreeMap<String, Entry>,
    /// file it was read from or written to (for messages)
    pub path: PathBuf,
}

impl Checkpoint {
    /// An empty checkpoint.
    pub fn new() -> Self {
        Self::default()
    }
    /// Store an f64 array.
    pub fn put_f64(&mut self, name: &str, v: &[f64]) {
        self.entries
            .insert(name.to_string(), Entry::F64(v.to_vec()));
    }
    /// Store one f64.
    pub fn put_scalar(&mut self, name: &str, v: f64) {
        self.put_f64(name, &[v]);
    }
    /// Store a u64 array.
    pub fn put_u64(&mut self, name: &str, v: &[u64]) {
        self.entries
            .insert(name.to_string(), Entry::U64(v.to_vec()));
    }
    /// Store one u64.
    pub fn put_count(&mut self, name: &str, v: u64) {
        self.put_u64(name, &[v]);
    }
    fn entry_err(&self, name: &str, msg: impl Into<String>) -> CheckpointError {
        CheckpointError::Entry {
            path: self.path.display().to_string(),
            name: name.to_string(),
            msg: msg.into(),
        }
    }
    /// An f64 array; `len` checks its length when given.
    pub fn f64s(&self, name: &str, len: Option<usize>) -> Result<&[f64], CheckpointError> {
        match self.entries.get(name) {
            Some(Entry::F64(v)) => match len {
                Some(n) if v.len() != n => {
                    Err(self.entry_err(name, format!("has {} values, expected {n}", v.len())))
                }
                _ => Ok(v),
            },
            Some(Entry::U64(_)) => Err(self.entry_err(name, "holds counters, expected numbers")),
            None => Err(self.entry_err(name, "missing")),
        }
    }
    /// Whether an entry exists.
    pub fn has(&self, name: &str) -> bool {
        self.entries.contains_key(name)
    }
    /// One f64.
    pub fn scalar(&self, name: &str) -> Result<f64, CheckpointError> {
        Ok(self.f64s(name, Some(1))?[0])
    }
    /// A u64 array; `len` checks its length when given.
    pub fn u64s(&self, name: &str, len: Option<usize>) -> Result<&[u64], CheckpointError> {
        match self.entries.get(name) {
            Some(Entry::U64(v)) => match len {
                Some(n) if v.len() != n => {
                    Err(self.entry_err(name, format!("has {} values, expected {n}", v.len())))
                }
                _ => Ok(v),
            },
            Some(Entry::F64(_)) => Err(self.entry_err(name, "holds numbers, expected counters")),
            None => Err(self.entry_err(name, "missing")),
        }
    }
    /// One u64.
    pub fn count(&self, name: &str) -> Result<u64, CheckpointError> {
        Ok(self.u64s(name, Some(1))?[0])
    }

    /// Bytes the file will take.
    pub fn file_size(&self) -> u64 {
        let mut n = 8 + 4 + 8 + 8 + 8;
        for (k, e) in &self.entries {
            n += 2 + k.len() as u64 + 1 + 8;
            n += 8 * match e {
                Entry::F64(v) => v.len() as u64,
                Entry::U64(v) => v.len() as u64,
            };
        }
        n
    }

    /// Write to `path` atomically (`<path>.tmp`, sync, rename, sync the folder).
    pub fn write(&self, path: &Path) -> Result<(), CheckpointError> {
        let tmp = tmp_name(path);
        let io = |p: &Path, action: &'static str| {
            let p = p.display().to_string();
            move |source| CheckpointError::Io {
                path: p,
                action,
                source,
            }
        };
        let result = (|| {
            let file = File::create(&tmp).map_err(io(&tmp, "create"))?;
            let mut w = HashingWriter {
                inner: BufWriter::with_capacity(1 << 20, file),
                hash: Fnv::new(),
            };
            w.put(MAGIC).map_err(io(&tmp, "write"))?;
            w.put(&VERSION.to_le_bytes()).map_err(io(&tmp, "write"))?;
            w.put(&(self.entries.len() as u64).to_le_bytes())
                .map_err(io(&tmp, "write"))?;
            for (name, e) in &self.entries {
                let nb = name.as_bytes();
                w.put(&(nb.len() as u16).to_le_bytes())
                    .map_err(io(&tmp, "write"))?;
                w.put(nb).map_err(io(&tmp, "write"))?;
                let (kind, len) = match e {
                    Entry::F64(v) => (0u8, v.len()),
                    Entry::U64(v) => (1u8, v.len()),
                };
                w.put(&[kind]).map_err(io(&tmp, "write"))?;
                w.put(&(len as u64).to_le_bytes())
                    .map_err(io(&tmp, "write"))?;
                let mut buf = Vec::with_capacity(8 * 4096);
                let mut flush_chunks = |words: &mut dyn Iterator<Item = u64>| {
                    buf.clear();
                    for x in words {
                        buf.extend_from_slice(&x.to_le_bytes());
                        if buf.len() >= 8 * 4096 {
                            w.put(&buf)?;
                            buf.clear();
                        }
                    }
                    w.put(&buf)
                };
                match e {
                    Entry::F64(v) => flush_chunks(&mut v.iter().map(|x| x.to_bits())),
                    Entry::U64(v) => flush_chunks(&mut v.iter().copied()),
                }
                .map_err(io(&tmp, "write"))?;
            }
            let h = w.hash.0;
            let mut inner = w.inner;
            inner
                .write_all(&h.to_le_bytes())
                .and_then(|()| inner.write_all(END))
                .and_then(|()| inner.flush())
                .map_err(io(&tmp, "write"))?;
            let file = inner
                .into_inner()
                .map_err(|e| io(&tmp, "write")(e.into_error()))?;
            file.sync_all().map_err(io(&tmp, "sync"))?;
            drop(file);
            fs::rename(&tmp, path).map_err(io(path, "rename the temporary file over"))?;
            if let Some(dir) = path.parent() {
                // make the rename durable; not all file systems allow syncing a folder
                if let Ok(d) = File::open(if dir.as_os_str().is_empty() {
                    Path::new(".")
                } else {
                    dir
                }) {
                    let _ = d.sync_all();
                }
            }
            Ok(())
        })();
        if result.is_err() {
            let _ = fs::remove_file(&tmp);
        }
        result
    }

    /// Read and verify a checkpoint file.
    pub fn read(path: &Path) -> Result<Checkpoint, CheckpointError> {
        let p = path.display().to_string();
        let mut bytes = Vec::new();
        File::open(path)
            .and_then(|mut f| f.read_to_end(&mut bytes))
            .map_err(|source| CheckpointError::Io {
                path: p.clone(),
                action: "read",
                source,
            })?;
        Self::parse(&bytes, path)
    }

    /// Parse and verify the bytes of a checkpoint file (`path` names it in messages).
    pub fn parse(bytes: &[u8], path: &Path) -> Result<Checkpoint, CheckpointError> {
        let bad = |msg: String| CheckpointError::Invalid {
            path: path.display().to_string(),
            msg,
        };
        if bytes.len() < 8 + 4 + 8 + 16 {
            return Err(bad(format!("only {} bytes long", bytes.len())));
        }
        if &bytes[..8] != MAGIC {
            return Err(bad("does not start with the checkpoint marker".into()));
        }
        let (body, tail) = bytes.split_at(bytes.len() - 16);
        if &tail[8..] != END {
            return Err(bad(
                "does not end with the end marker (cut short while being written?)".into(),
            ));
        }
        let stored = u64::from_le_bytes(tail[..8].try_into().expect("8 bytes"));
        let mut h = Fnv::new();
        h.update(body);
        if h.0 != stored {
            return Err(bad("checksum mismatch (the file is damaged)".into()));
        }
        let mut r = Reader { b: body, at: 8 };
        let version = u32::from_le_bytes(
            r.take(4)
                .ok_or_else(|| bad("cut header".into()))?
                .try_into()
                .expect("4"),
        );
        if version != VERSION {
            return Err(bad(format!(
                "format version {version}; this lahar reads version {VERSION}"
            )));
        }
        let n = r.u64().ok_or_else(|| bad("cut header".into()))?;
        let mut entries = BTreeMap::new();
        for k in 0..n {
            let cut = || bad(format!("entry {k} is cut short"));
            let nl = u16::from_le_bytes(r.take(2).ok_or_else(cut)?.try_into().expect("2"));
            let name = std::str::from_utf8(r.take(nl as usize).ok_or_else(cut)?)
                .map_err(|_| bad(format!("entry {k} has a name that is not UTF-8")))?
                .to_string();
            let kind = r.take(1).ok_or_else(cut)?[0];
            let len = r.u64().ok_or_else(cut)?;
            let nbytes = len
                .checked_mul(8)
                .and_then(|x| usize::try_from(x).ok())
                .ok_or_else(cut)?;
            let data = r.take(nbytes).ok_or_else(cut)?;
            let words = data
                .chunks_exact(8)
                .map(|c| u64::from_le_bytes(c.try_into().expect("8")));
            let e = match kind {
                0 => Entry::F64(words.map(f64::from_bits).collect()),
                1 => Entry::U64(words.collect()),
                _ => return Err(bad(format!("entry `{name}` has unknown kind {kind}"))),
            };
            entries.insert(name, e);
        }
        if r.at != body.len() {
            return Err(bad(format!(
                "{} stray bytes after the last entry",
                body.len() - r.at
            )));
        }
        Ok(Checkpoint {
            entries,
            path: path.to_path_buf(),
        })
    }
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let end = self.at.checked_add(n)?;
        let s = self.b.get(self.at..end)?;
        self.at = end;
        Some(s)
    }
    fn u64(&mut self) -> Option<u64> {
        Some(u64::from_le_bytes(self.take(8)?.try_into().ok()?))
    }
}

/// 64-bit FNV-1a.
#[derive(Debug, Clone, Copy)]
pub struct Fnv(pub u64);

impl Fnv {
    /// Offset basis.
    pub fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    /// Hash more bytes.
    pub fn update(&mut self, bytes: &[u8]) {
        let mut h = self.0;
        for &b in bytes {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
        self.0 = h;
    }
    /// Hash f64 values bit for bit.
    pub fn update_f64(&mut self, v: &[f64]) {
        for x in v {
            self.update(&x.to_bits().to_le_bytes());
        }
    }
}

impl Default for Fnv {
    fn default() -> Self {
        Self::new()
    }
}

struct HashingWriter<W: Write> {
    inner: W,
    hash: Fnv,
}

impl<W: Write> HashingWriter<W> {
    fn put(&mut self, b: &[u8]) -> std::io::Result<()> {
        self.hash.update(b);
        self.inner.write_all(b)
    }
}

fn tmp_name(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(".tmp");
    PathBuf::from(s)
}

/// The checkpoints of one run: `<dir>/<name>_step<NNNNNNNNNNNN>.ckpt` (step number, zero
/// padded, so names sort by step).
#[derive(Debug, Clone)]
pub struct CheckpointSet {
    /// folder
    pub dir: PathBuf,
    /// run name
    pub name: String,
}

impl CheckpointSet {
    /// The checkpoints of run `name` in `dir`.
    pub fn new(dir: &Path, name: &str) -> Self {
        Self {
            dir: dir.to_path_buf(),
            name: name.to_string(),
        }
    }

    /// Path of the checkpoint taken after `step` steps.
    pub fn path_for(&self, step: u64) -> PathBuf {
        self.dir.join(format!("{}_step{step:012}.ckpt", self.name))
    }

    /// Existing checkpoint files (and leftover `.tmp` files), newest (highest step) first.
    pub fn list(&self) -> (Vec<(u64, PathBuf)>, Vec<PathBuf>) {
        let prefix = format!("{}_step", self.name);
        let mut found = Vec::new();
        let mut tmps = Vec::new();
        if let Ok(rd) = fs::read_dir(&self.dir) {
            for e in rd.flatten() {
                let fname = e.file_name();
                let Some(f) = fname.to_str() else { continue };
                let Some(rest) = f.strip_prefix(&prefix) else {
                    continue;
                };
                if let Some(num) = rest.strip_suffix(".ckpt") {
                    if num.len() == 12 && num.bytes().all(|b| b.is_ascii_digit()) {
                        if let Ok(s) = num.parse::<u64>() {
                            found.push((s, e.path()));
                        }
                    }
                } else if rest.ends_with(".ckpt.tmp") {
                    tmps.push(e.path());
                }
            }
        }
        found.sort_by_key(|f| std::cmp::Reverse(f.0));
        (found, tmps)
    }

    /// The newest checkpoint that reads back intact, with the reasons the newer ones were
    /// skipped.
    pub fn newest_valid(&self) -> (Option<Checkpoint>, Vec<String>) {
        let mut skipped = Vec::new();
        for (_, p) in self.list().0 {
            match Checkpoint::read(&p) {
                Ok(c) => return (Some(c), skipped),
                Err(e) => skipped.push(e.to_string()),
            }
        }
        (None, skipped)
    }

    /// Write a checkpoint taken after `step` steps, then remove all but the newest
    /// [`KEEP`] (and any leftover temporary file). Returns its path.
    pub fn write(&self, step: u64, ck: &Checkpoint) -> Result<PathBuf, CheckpointError> {
        let path = self.path_for(step);
        ck.write(&path)?;
        let (found, tmps) = self.list();
        for (_, p) in found.iter().skip(KEEP) {
            let _ = fs::remove_file(p);
        }
        for p in tmps {
            let _ = fs::remove_file(p);
        }
        Ok(path)
    }

    /// Remove every checkpoint of this run (a fresh run starts clean).
    pub fn remove_all(&self) -> Result<usize, CheckpointError> {
        let (found, tmps) = self.list();
        let n = found.len();
        for p in found.iter().map(|(_, p)| p).chain(tmps.iter()) {
            fs::remove_file(p).map_err(|source| CheckpointError::Io {
                path: p.display().to_string(),
                action: "remove the old checkpoint",
                source,
            })?;
        }
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("lahar_ckpt_{tag}_{}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn round_trip_is_bitwise_and_keeps_two() {
        let d = dir("rt");
        let set = CheckpointSet::new(&d, "run");
        let mut c = Checkpoint::new();
        let v = vec![
            1.0,
            -0.0,
            f64::NAN,
            f64::INFINITY,
            1e-310,
            std::f64::consts::PI,
        ];
        c.put_f64("h", &v);
        c.put_count("steps", 42);
        c.put_u64("records", &[3, 0, 7]);
        for step in [10, 20, 30] {
            set.write(step, &c).unwrap();
        }
        let (found, tmps) = set.list();
        assert_eq!(found.iter().map(|f| f.0).collect::<Vec<_>>(), vec![30, 20]);
        assert!(tmps.is_empty());
        let back = Checkpoint::read(&set.path_for(30)).unwrap();
        let h = back.f64s("h", Some(6)).unwrap();
        for (a, b) in h.iter().zip(&v) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
        assert_eq!(back.count("steps").unwrap(), 42);
        assert_eq!(back.u64s("records", None).unwrap(), &[3, 0, 7]);
        assert!(back.f64s("h", Some(5)).is_err());
        assert!(back.count("h").is_err());
        assert!(back
            .scalar("missing")
            .unwrap_err()
            .to_string()
            .contains("missing"));
        assert_eq!(fs::metadata(set.path_for(30)).unwrap().len(), c.file_size());
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn damaged_files_are_invalid_and_skipped() {
        let d = dir("bad");
        let set = CheckpointSet::new(&d, "run");
        let mut c = Checkpoint::new();
        c.put_f64("h", &[1.0, 2.0, 3.0]);
        set.write(1, &c).unwrap();
        c.put_f64("h", &[4.0, 5.0, 6.0]);
        set.write(2, &c).unwrap();
        let newest = set.path_for(2);
        let bytes = fs::read(&newest).unwrap();
        // every truncation is invalid
        for cut in 0..bytes.len() {
            assert!(
                Checkpoint::parse(&bytes[..cut], &newest).is_err(),
                "cut {cut}"
            );
        }
        // every single-byte flip is invalid
        for i in 0..bytes.len() {
            let mut b = bytes.clone();
            b[i] ^= 0x10;
            assert!(Checkpoint::parse(&b, &newest).is_err(), "flip {i}");
        }
        fs::write(&newest, &bytes[..bytes.len() - 3]).unwrap();
        let (ck, skipped) = set.newest_valid();
        assert_eq!(ck.unwrap().f64s("h", None).unwrap(), &[1.0, 2.0, 3.0]);
        assert_eq!(skipped.len(), 1);
        assert!(skipped[0].contains("end marker"), "{}", skipped[0]);
        assert_eq!(set.remove_all().unwrap(), 2);
        assert!(set.newest_valid().0.is_none());
        fs::remove_dir_all(&d).unwrap();
    }
}
