//! Guards of a run: stop requests from SIGINT/SIGTERM, the non-finite check of every value
//! written to an output, the typed errors a guarded run stops with, and the memory and
//! output-size estimate made before a run starts (with a check that the output folder is
//! writable and not full).
//!
//! Signals: [`StopFlag::install`] makes the first SIGINT or SIGTERM only *request* a stop
//! (the run finishes its step, writes a checkpoint, flushes its outputs and exits with
//! `128 + signal`); a second one terminates at once with the same status.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

use thiserror::Error;

/// A stop request shared between a signal handler (or any other thread) and the run loop.
#[derive(Debug, Clone, Default)]
pub struct StopFlag {
    /// signal number that asked for the stop (0: none)
    signal: Arc<AtomicUsize>,
    /// set by the first signal: arms the immediate exit on the second
    armed: Arc<AtomicBool>,
}

impl StopFlag {
    /// A flag no signal is connected to (set it with [`StopFlag::request`]).
    pub fn new() -> Self {
        Self::default()
    }

    /// Connect SIGINT and SIGTERM to a new flag: the first signal requests a stop, a
    /// second terminates the process with status `128 + signal`.
    pub fn install() -> std::io::Result<Self> {
        use signal_hook::consts::{SIGINT, SIGTERM};
        let f = Self::new();
        for sig in [SIGINT, SIGTERM] {
            // order matters: the shutdown check runs before the flag is armed
            signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, f.armed.clone())?;
            signal_hook::flag::register(sig, f.armed.clone())?;
            signal_hook::flag::register_usize(sig, f.signal.clone(), sig as usize)?;
        }
        Ok(f)
    }

    /// Ask for a stop as if `signal` had arrived.
    pub fn request(&self, signal: i32) {
        self.armed.store(true, Ordering::SeqCst);
        self.signal.store(signal.max(1) as usize, Ordering::SeqCst);
    }

    /// The signal that asked for a stop, if any.
    pub fn requested(&self) -> Option<i32> {
        match self.signal.load(Ordering::SeqCst) {
            0 => None,
            s => Some(s as i32),
        }
    }
}

/// Conventional name of a signal number.
pub fn signal_name(signal: i32) -> String {
    match signal {
        libc::SIGINT => "SIGINT".into(),
        libc::SIGTERM => "SIGTERM".into(),
        libc::SIGHUP => "SIGHUP".into(),
        s => format!("signal {s}"),
    }
}

/// The typed reasons a guarded run stops early. The binary maps them to exit codes.
#[derive(Debug, Error)]
pub enum RunStopped {
    /// A stop was requested (SIGINT/SIGTERM): the step was finished, a checkpoint written
    /// and the outputs flushed.
    #[error("interrupted by {signal_name} at t = {time} s (step {step}); checkpoint written to {checkpoint}; outputs flushed up to it. Resume with: {resume_command}", signal_name = signal_name(*.signal), checkpoint = .checkpoint.display())]
    Interrupted {
        /// signal number
        signal: i32,
        /// model time reached
        time: f64,
        /// steps taken
        step: u64,
        /// checkpoint written
        checkpoint: PathBuf,
        /// the command line that resumes the run
        resume_command: String,
    },
    /// A state value became non-finite (or a depth negative beyond round-off).
    #[error("the state became invalid: {detail}. Nothing non-finite was written; the last good state (t = {last_good_time} s, step {last_good_step}) is in {snapshot}")]
    NonFinite {
        /// the solver's description (cell index and coordinates, time, step, variables)
        detail: String,
        /// model time of the last good state
        last_good_time: f64,
        /// step of the last good state
        last_good_step: u64,
        /// diagnostic snapshot of the last good state
        snapshot: PathBuf,
    },
}

impl RunStopped {
    /// Process exit status for this stop: `128 + signal` for an interruption, 3 for an
    /// invalid state.
    pub fn exit_code(&self) -> u8 {
        match self {
            RunStopped::Interrupted { signal, .. } => (128 + signal).clamp(1, 255) as u8,
            RunStopped::NonFinite { .. } => 3,
        }
    }
}

/// A non-finite value found in something about to be written.
#[derive(Debug, Error)]
#[error("{what} `{field}` is {value} at cell {cell} ({x:.3}, {y:.3}) at t = {time} s; refusing to write a non-finite value")]
pub struct NonFiniteValue {
    /// what was being written
    pub what: String,
    /// field name
    pub field: String,
    /// cell index
    pub cell: usize,
    /// world x of the cell centroid
    pub x: f64,
    /// world y of the cell centroid
    pub y: f64,
    /// offending value
    pub value: f64,
    /// model time
    pub time: f64,
}

/// Check that every value of every field is finite; the error names the first bad one.
/// `centroid` gives the world coordinates of a cell for the message.
pub fn check_finite(
    what: &str,
    names: &[&str],
    fields: &[&[f64]],
    time: f64,
    centroid: impl Fn(usize) -> [f64; 2],
) -> Result<(), NonFiniteValue> {
    for (name, f) in names.iter().zip(fields) {
        if let Some(c) = f.iter().position(|v| !v.is_finite()) {
            let p = centroid(c);
            return Err(NonFiniteValue {
                what: what.to_string(),
                field: name.to_string(),
                cell: c,
                x: p[0],
                y: p[1],
                value: f[c],
                time,
            });
        }
    }
    Ok(())
}

/// Estimated memory and output size of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct ResourceEstimate {
    /// resident memory of mesh, solver and outputs (bytes)
    pub memory: u64,
    /// NetCDF time series (bytes)
    pub netcdf: u64,
    /// VTK snapshots, uncompressed upper bound (bytes)
    pub vtk: u64,
    /// gauge files (bytes)
    pub gauges: u64,
    /// the checkpoints kept at once (bytes)
    pub checkpoints: u64,
    /// GeoTIFF maps (bytes)
    pub maps: u64,
}

impl ResourceEstimate {
    /// Everything written to the output folder (bytes).
    pub fn output_total(&self) -> u64 {
        self.netcdf + self.vtk + self.gauges + self.checkpoints + self.maps
    }
}

/// What the estimate needs to know of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSize {
    /// cells
    pub cells: usize,
    /// nodes
    pub nodes: usize,
    /// edges
    pub edges: usize,
    /// fields per snapshot
    pub fields: usize,
    /// snapshots (including t = 0 and the end)
    pub snapshots: u64,
    /// gauge records (an estimate when gauges record every step)
    pub gauge_records: u64,
    /// gauges
    pub gauges: usize,
    /// NetCDF on
    pub netcdf: bool,
    /// VTK on
    pub vtk: bool,
    /// checkpoints on
    pub checkpoints: bool,
    /// pixels of each GeoTIFF map (0: none)
    pub map_pixels: u64,
}

/// Estimate memory and output size. Memory counts the mesh (about 30 words per cell and
/// edge), the solver (state, work arrays, gradients: about 40 words per cell and 6 per edge)
/// and the run driver (fields, maps, gauge records); outputs count 8 bytes per stored value.
pub fn estimate(s: &RunSize) -> ResourceEstimate {
    let (c, n, e) = (s.cells as u64, s.nodes as u64, s.edges as u64);
    let f = s.fields as u64;
    let mesh = 8 * (16 * c + 4 * n + 14 * e);
    let solver = 8 * (40 * c + 6 * e);
    let driver = 8 * ((f + 5) * c) + 8 * s.gauge_records * s.gauges as u64 * (f + 1);
    let vtk_static = 8 * (3 * n + 4 * c + n);
    ResourceEstimate {
        memory: mesh + solver + driver + if s.vtk { vtk_static } else { 0 },
        netcdf: if s.netcdf {
            8 * (2 * n + 6 * c + 2 * e) + 8 * s.snapshots * (f * c + 8)
        } else {
            0
        },
        vtk: if s.vtk {
            (s.snapshots + 1) * (vtk_static + 8 * (f + 1) * c + 2048)
        } else {
            0
        },
        gauges: if s.gauges > 0 {
            // CSV rows of about 24 characters per value, plus the NetCDF copy
            s.gauge_records * s.gauges as u64 * (f + 5) * (24 + 8)
        } else {
            0
        },
        checkpoints: if s.checkpoints {
            2 * 8 * (8 * c + s.snapshots + 64)
        } else {
            0
        },
        maps: 3 * 4 * s.map_pixels,
    }
}

/// Human-readable byte count.
pub fn human_bytes(b: u64) -> String {
    let b = b as f64;
    if b < 1024.0 {
        format!("{b} B")
    } else if b < 1024.0 * 1024.0 {
        format!("{:.1} KiB", b / 1024.0)
    } else if b < 1024.0 * 1024.0 * 1024.0 {
        format!("{:.1} MiB", b / (1024.0 * 1024.0))
    } else {
        format!("{:.2} GiB", b / (1024.0 * 1024.0 * 1024.0))
    }
}

/// Bytes available to this user in the file system holding `dir` (None if unknown).
pub fn free_space(dir: &Path) -> Option<u64> {
    use std::os::unix::ffi::OsStrExt;
    let c = std::ffi::CString::new(dir.as_os_str().as_bytes()).ok()?;
    let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
    // SAFETY: `c` is a valid NUL-terminated path and `st` a properly sized out-parameter.
    let r = unsafe { libc::statvfs(c.as_ptr(), &mut st) };
    if r != 0 {
        return None;
    }
    Some(st.f_bavail as u64 * st.f_frsize as u64)
}

/// Why the output folder cannot take the run.
#[derive(Debug, Error)]
pub enum OutputFolderError {
    /// The folder cannot be created or written.
    #[error("the output folder {dir} is not writable: cannot {action}: {source}")]
    Unwritable {
        /// folder
        dir: String,
        /// what failed
        action: &'static str,
        /// OS error
        source: std::io::Error,
    },
    /// The file system is full.
    #[error("the output folder {dir} is on a full file system ({free} free; this run needs about {need}): free some space or choose another folder with --out")]
    Full {
        /// folder
        dir: String,
        /// free space
        free: String,
        /// estimated need
        need: String,
    },
}

/// Create `dir` if missing and prove it writable by writing, syncing and removing a small
/// probe file; a full file system is reported as [`OutputFolderError::Full`].
pub fn probe_output_folder(dir: &Path, need: u64) -> Result<(), OutputFolderError> {
    let d = dir.display().to_string();
    let unwritable = |action, source| OutputFolderError::Unwritable {
        dir: d.clone(),
        action,
        source,
    };
    std::fs::create_dir_all(dir).map_err(|e| unwritable("create it", e))?;
    let probe = dir.join(format!(".lahar_probe_{}", std::process::id()));
    let res = (|| {
        use std::io::Write;
        let mut f = std::fs::File::create(&probe)?;
        f.write_all(&[0u8; 4096])?;
        f.sync_all()
    })();
    let _ = std::fs::remove_file(&probe);
    if let Err(e) = res {
        if e.raw_os_error() == Some(libc::ENOSPC) || e.raw_os_error() == Some(libc::EDQUOT) {
            return Err(OutputFolderError::Full {
                dir: d,
                free: human_bytes(free_space(dir).unwrap_or(0)),
                need: human_bytes(need),
            });
        }
        return Err(unwritable("write a file in it", e));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stop_flag_reports_the_signal() {
        let f = StopFlag::new();
        assert_eq!(f.requested(), None);
        f.clone().request(libc::SIGTERM);
        assert_eq!(f.requested(), Some(libc::SIGTERM));
        assert_eq!(signal_name(libc::SIGTERM), "SIGTERM");
    }

    #[test]
    fn check_finite_names_field_and_cell() {
        let a = [1.0, 2.0, 3.0];
        let b = [0.0, f64::NAN, 1.0];
        let e = check_finite("snapshot", &["h", "u"], &[&a, &b], 2.5, |c| {
            [c as f64, 10.0]
        })
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("`u`")
                && e.contains("cell 1")
                && e.contains("(1.000, 10.000)")
                && e.contains("t = 2.5"),
            "{e}"
        );
        assert!(check_finite("x", &["h"], &[&a], 0.0, |_| [0.0, 0.0]).is_ok());
    }

    #[test]
    fn estimate_scales_with_snapshots() {
        let s = RunSize {
            cells: 1000,
            nodes: 600,
            edges: 1600,
            fields: 5,
            snapshots: 11,
            gauge_records: 0,
            gauges: 0,
            netcdf: true,
            vtk: false,
            checkpoints: false,
            map_pixels: 0,
        };
        let a = estimate(&s);
        let b = estimate(&RunSize { snapshots: 21, ..s });
        // each snapshot adds 5 fields × 1000 cells × 8 bytes (+ 64 bytes of scalars)
        assert_eq!(b.netcdf - a.netcdf, 10 * (5 * 1000 * 8 + 64));
        assert!(a.memory > 8 * 40 * 1000);
    }

    #[test]
    fn probe_refuses_a_file_as_folder() {
        let d = std::env::temp_dir().join(format!("lahar_probe_{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let file = d.join("plain");
        std::fs::write(&file, "x").unwrap();
        let e = probe_output_folder(&file.join("out"), 0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("not writable") && e.contains("plain"), "{e}");
        assert!(probe_output_folder(&d.join("ok"), 0).is_ok());
        assert!(free_space(&d).is_some());
        std::fs::remove_dir_all(&d).unwrap();
    }
}
