//! Solvers: each composes a model's physics, the mesh, a numerical flux and a time
//! integrator into a fixed, timed step pipeline.

#[cfg(target_arch = "x86_64")]
pub(crate) mod lanes;
#[cfg(target_arch = "x86_64")]
pub(crate) mod lanes8;
pub(crate) mod par;
pub mod shallow_water;
pub mod two_phase;

pub use shallow_water::{
    Friction, Limiter, Order, SchemeOptions, ShallowWaterSolver, StaticFields, Stepping, SwState,
};
pub use two_phase::{
    Member, TwoPhaseOptions, TwoPhaseParams, TwoPhaseSolver, TwoPhaseState, TwoPhaseStatics,
};

use std::time::{Duration, Instant};

/// Whether the CPU runs AVX2 (x86-64; each solver checks once at construction). The solvers'
/// AVX2 copies of their kernels are the same source compiled for wider vectors: without FMA
/// contraction the results are bitwise identical to the baseline build.
pub(crate) fn detect_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Whether the CPU runs AVX-512F and AVX-512VL (the solvers' AVX-512 copies of their AVX2
/// lane kernels: the same source with 32 vector registers and mask registers).
pub(crate) fn detect_avx512() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512vl")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The size of this machine's last-level cache in bytes: the largest `size` under
/// `/sys/devices/system/cpu/cpu0/cache/index*/` (Linux), read once; 32 MiB where that is not
/// readable. The solvers switch on their software prefetching where their arrays do not fit
/// in half of it (the hardware prefetchers serve a cache-resident step; see
/// docs/performance.md §7).
pub fn last_level_cache_bytes() -> usize {
    static LLC: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *LLC.get_or_init(|| read_cache_sizes().into_iter().max().unwrap_or(32 << 20))
}

/// The `size` files of the cache levels of CPU 0 (e.g. `32768K`), in bytes.
fn read_cache_sizes() -> Vec<usize> {
    (0..8)
        .map_while(|i| {
            std::fs::read_to_string(format!("/sys/devices/system/cpu/cpu0/cache/index{i}/size"))
                .ok()
        })
        .filter_map(|text| parse_cache_size(&text))
        .collect()
}

/// A sysfs cache `size` (`48K`, `32M`, or plain bytes) in bytes; `None` if it is none of these.
fn parse_cache_size(text: &str) -> Option<usize> {
    let t = text.trim();
    let (digits, unit) = if let Some(d) = t.strip_suffix('K') {
        (d, 1 << 10)
    } else if let Some(d) = t.strip_suffix('M') {
        (d, 1 << 20)
    } else {
        (t, 1)
    };
    digits.parse::<usize>().ok().map(|v| v * unit)
}

#[cfg(test)]
mod tests {
    use super::parse_cache_size;

    #[test]
    fn cache_sizes_parse_as_sysfs_writes_them() {
        assert_eq!(parse_cache_size("32768K\n"), Some(32 << 20));
        assert_eq!(parse_cache_size("48K"), Some(48 << 10));
        assert_eq!(parse_cache_size("2M"), Some(2 << 20));
        assert_eq!(parse_cache_size("4096"), Some(4096));
        assert_eq!(parse_cache_size("large"), None);
        assert_eq!(parse_cache_size(""), None);
    }
}

/// Wall time spent per named phase of a solver's step pipeline (indexed like the solver's
/// `PHASES`).
#[derive(Debug, Clone, Default)]
pub struct PhaseTimers {
    /// durations, one per phase
    pub total: [Duration; 6],
}

impl PhaseTimers {
    /// Add the time since `since` to phase `p`; returns now.
    pub(crate) fn add(&mut self, p: impl Into<usize>, since: Instant) -> Instant {
        let now = Instant::now();
        self.total[p.into()] += now - since;
        now
    }
}
