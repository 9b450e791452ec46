//! A team of threads that runs all the phases of one solver step inside ONE rayon region.
//!
//! A rayon parallel loop per pass costs a region per pass (6–12 per shallow-water step); at
//! 10⁴ cells a pass lasts 10–50 µs, and a rayon worker that has gone to sleep between two
//! regions takes 10–20 µs to wake on a KVM guest. A [`Team`] keeps its helpers between the
//! phases of a step: they wait for the next phase spinning briefly, then yielding, then
//! parked on a condition variable (the machine may be oversubscribed: a waiting helper must
//! not hold a core while the thread it waits for is descheduled).
//!
//! Protocol ([`Team::run`], [`Team::phase`]):
//! * the calling thread is the *leader*: it runs the step's serial code and publishes each
//!   phase as `units` work units and a job `Fn(unit)`. The units are split into one
//!   contiguous part per member (part `p` = units `p·n/T .. (p+1)·n/T`); every member
//!   first takes the units of its own part in order (the same cells and edges land on the
//!   same core phase after phase: cache locality), then steals what is left of the others;
//! * every unit is handed out exactly once: a compare-and-swap on a per-part word tagged
//!   with the phase number, so a job may write the unit's own range of an output through
//!   [`SharedSlice`];
//! * [`Team::phase`] returns when every unit of the phase is done: everything the phase
//!   wrote is visible to the leader and to every later phase (release/acquire on the done
//!   counter and on the phase words) — the phases are separated as by a barrier;
//! * the helpers are tasks spawned into the current rayon pool, and they outlive a run: after
//!   one, each waits a moment ([`LINGER`]) for the team's next run (the next step) before it
//!   returns to the pool, so that consecutive steps find their helpers awake instead of
//!   waking a parked worker for every step. The leader never waits for a helper to *arrive*:
//!   a helper that starts late (or only after the step: every worker busy) finds the units
//!   taken, and the leader does all the work itself. So a step never deadlocks whatever else
//!   the pool runs, and a team of one runs every job inline in unit order, without any atomic
//!   operation (the serial path).
//!
//! Values never depend on which member ran a unit: the jobs write per-unit results that
//! the leader reduces in unit order.

use std::any::Any;
use std::marker::PhantomData;
use std::ops::Range;
use std::panic::{self, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicPtr, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;

/// Bits of the unit index and of the part end in a part word (the top 16 bits tag the phase).
const INDEX_BITS: u32 = 24;
const INDEX_MASK: u64 = (1 << INDEX_BITS) - 1;
const TAG_SHIFT: u32 = 2 * INDEX_BITS;
const TAG_MASK: u64 = 0xffff;
/// Most units one phase may have.
pub(crate) const MAX_UNITS: usize = INDEX_MASK as usize;

/// Busy-wait rounds (16 `spin_loop` hints each: some 30–60 µs in all on a recent Xeon, where
/// PAUSE takes about 140 cycles) before a waiting member starts yielding.
const SPIN_ROUNDS: u32 = 64;
/// `yield_now` rounds before a waiting helper parks on the condition variable.
const YIELD_ROUNDS: u32 = 64;
/// Longest park before a helper looks again by itself (a safety net: wake-ups are sent).
const PARK_TIMEOUT: Duration = Duration::from_millis(1);
/// How long a helper waits for the team's next [`Team::run`] after one has finished before it
/// returns to the pool (spinning, then yielding). Between two steps of a run the caller does
/// serial work (maxima, gauges) for some µs; a helper that returned to the pool there had to
/// be woken for the next step, and on a KVM guest that took about a whole 10k-cell step in
/// 25–56 % of the steps (docs/performance.md §7).
const LINGER: Duration = Duration::from_millis(2);

/// One phase word per part, on its own cache line (the members claim from different parts).
#[repr(align(128))]
struct PartWord(AtomicU64);

/// The job of the current phase, on the leader's stack while the phase runs.
struct JobRef<'a> {
    job: &'a (dyn Fn(usize) + Sync),
}

/// A team of `members` threads (the caller and `members − 1` rayon tasks) running the
/// phases of one step; see the module documentation. Reusable from step to step.
pub(crate) struct Team {
    members: usize,
    parts: Box<[PartWord]>,
    /// tag of the current phase (increases by one per phase, never reset)
    epoch: AtomicU64,
    /// units of the current phase done
    done: AtomicUsize,
    /// the current phase's job (dereferenced only after claiming a unit of the phase)
    job: AtomicPtr<JobRef<'static>>,
    /// the leader has left [`Team::run`]: helpers wait [`LINGER`] for the next run, then return
    finished: AtomicBool,
    /// helpers spawned and not yet returned to the pool (running, lingering or still queued)
    helpers: AtomicUsize,
    /// the first panic of a unit run by a helper, stored before the unit counts as done and
    /// raised by the leader at the end of the phase
    helper_panic: Mutex<Option<Box<dyn Any + Send>>>,
    /// helpers parked on `wake`
    sleepers: AtomicUsize,
    lock: Mutex<()>,
    wake: Condvar,
}

impl Team {
    /// A team of `members` (≥ 1) threads.
    pub(crate) fn new(members: usize) -> Self {
        let members = members.max(1);
        Self {
            members,
            parts: (0..members).map(|_| PartWord(AtomicU64::new(0))).collect(),
            epoch: AtomicU64::new(0),
            done: AtomicUsize::new(0),
            job: AtomicPtr::new(std::ptr::null_mut()),
            finished: AtomicBool::new(true),
            helpers: AtomicUsize::new(0),
            helper_panic: Mutex::new(None),
            sleepers: AtomicUsize::new(0),
            lock: Mutex::new(()),
            wake: Condvar::new(),
        }
    }

    /// Number of members.
    pub(crate) fn members(&self) -> usize {
        self.members
    }

    /// Run `leader` on the calling thread with the team's helpers (a team of one has none).
    /// `leader` publishes phases with [`Self::phase`]. The helpers are tasks spawned into the
    /// current rayon pool; they outlive the run: each waits [`LINGER`] for the team's next
    /// run before it returns to the pool, so that consecutive steps find it awake. Only the
    /// helpers missing (none lingering or queued) are spawned.
    pub(crate) fn run<R>(self: &Arc<Self>, leader: impl FnOnce(&Team) -> R) -> R {
        if self.members == 1 {
            return leader(self);
        }
        self.finished.store(false, Ordering::SeqCst);
        self.wake_sleepers();
        let live = self.helpers.load(Ordering::SeqCst);
        for me in (live + 1)..self.members {
            self.helpers.fetch_add(1, Ordering::SeqCst);
            let team = Arc::clone(self);
            rayon::spawn(move || team.help(me));
        }
        /// Sets `finished` and wakes the helpers, also when the leader panics.
        struct Finish<'a>(&'a Team);
        impl Drop for Finish<'_> {
            fn drop(&mut self) {
                self.0.finished.store(true, Ordering::SeqCst);
                self.0.wake_sleepers();
            }
        }
        let _finish = Finish(self);
        leader(self)
    }

    /// Run `job(k)` for every unit `k < units` on the team, and return when all are done.
    /// Leader only (inside [`Self::run`]).
    pub(crate) fn phase(&self, units: usize, job: &(dyn Fn(usize) + Sync)) {
        if self.members == 1 {
            for k in 0..units {
                job(k);
            }
            return;
        }
        assert!(units <= MAX_UNITS, "{units} work units in one phase");
        let holder = JobRef { job };
        // the helpers dereference the job only after claiming a unit of this phase, and
        // this function returns only when every unit is done
        self.job.store(
            &holder as *const JobRef<'_> as *mut JobRef<'static>,
            Ordering::Release,
        );
        self.done.store(0, Ordering::Relaxed);
        let tag = self.epoch.load(Ordering::Relaxed).wrapping_add(1);
        let m = self.members;
        for (p, w) in self.parts.iter().enumerate() {
            let (begin, end) = (p * units / m, (p + 1) * units / m);
            w.0.store(pack(tag, begin, end), Ordering::Release);
        }
        self.epoch.store(tag, Ordering::SeqCst);
        self.wake_sleepers();
        // a unit's panic is raised only once every unit is done: until then the helpers
        // may still use the job and what it borrows from this stack
        let in_unit = self.work(0, tag);
        let mut round = 0u32;
        while self.done.load(Ordering::Acquire) != units {
            backoff(&mut round);
        }
        // a helper's unit panic was stored before its unit counted as done; taken in any
        // case, so that none is left over for a later phase
        let helper = self
            .helper_panic
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .take();
        if let Some(p) = in_unit.or(helper) {
            panic::resume_unwind(p);
        }
    }

    /// Take units of phase `tag`: own part first, then the others'; run them. A unit that
    /// panics still counts as done (so nobody waits for it forever); the leader's (`me` = 0)
    /// first panic is returned once no unit is left to take, a helper's is stored in
    /// `helper_panic` before its unit counts as done.
    fn work(&self, me: usize, tag: u64) -> Option<Box<dyn Any + Send>> {
        let mut failure = None;
        for i in 0..self.members {
            let part = (me + i) % self.members;
            while let Some(k) = self.claim(part, tag) {
                // SAFETY: a unit of phase `tag` was claimed, so the phase is not done and
                // its leader still holds the job (stored before the part words, which the
                // claim read with acquire).
                let job = unsafe { &*self.job.load(Ordering::Acquire) };
                let r = panic::catch_unwind(AssertUnwindSafe(|| (job.job)(k)));
                if let Err(p) = r {
                    if me == 0 {
                        failure.get_or_insert(p);
                    } else {
                        self.helper_panic
                            .lock()
                            .unwrap_or_else(|p| p.into_inner())
                            .get_or_insert(p);
                    }
                }
                self.done.fetch_add(1, Ordering::Release);
            }
        }
        failure
    }

    /// Claim the next unit of `part` in phase `tag`, if any is left.
    fn claim(&self, part: usize, tag: u64) -> Option<usize> {
        let w = &self.parts[part].0;
        let mut cur = w.load(Ordering::Acquire);
        loop {
            if cur >> TAG_SHIFT != tag & TAG_MASK {
                return None;
            }
            let next = (cur >> INDEX_BITS) & INDEX_MASK;
            if next >= cur & INDEX_MASK {
                return None;
            }
            match w.compare_exchange_weak(
                cur,
                cur + (1 << INDEX_BITS),
                Ordering::AcqRel,
                Ordering::Acquire,
            ) {
                Ok(_) => return Some(next as usize),
                Err(now) => cur = now,
            }
        }
    }

    /// Helper `me` (≥ 1): work on every phase published; between runs wait [`LINGER`] for
    /// the next one, then return to the pool.
    fn help(&self, me: usize) {
        let mut seen = None;
        loop {
            if self.finished.load(Ordering::Acquire) {
                if self.linger() {
                    continue;
                }
                self.helpers.fetch_sub(1, Ordering::SeqCst);
                return;
            }
            let e = self.epoch.load(Ordering::Acquire);
            if seen != Some(e) {
                seen = Some(e);
                // a unit panic is stored for the leader inside `work`
                self.work(me, e);
                continue;
            }
            self.wait_for_phase(e);
        }
    }

    /// Wait up to [`LINGER`] for the team's next run: true if it started.
    fn linger(&self) -> bool {
        let t0 = std::time::Instant::now();
        let mut round = 0u32;
        loop {
            if !self.finished.load(Ordering::SeqCst) {
                return true;
            }
            if round >= SPIN_ROUNDS && t0.elapsed() > LINGER {
                return false;
            }
            backoff(&mut round);
        }
    }

    /// Wait until a phase after `e` is published or the leader finished: spin, yield, park.
    fn wait_for_phase(&self, e: u64) {
        let ready =
            || self.epoch.load(Ordering::SeqCst) != e || self.finished.load(Ordering::SeqCst);
        let mut round = 0u32;
        while round < SPIN_ROUNDS + YIELD_ROUNDS {
            if ready() {
                return;
            }
            backoff(&mut round);
        }
        let mut guard = self.lock.lock().unwrap_or_else(|p| p.into_inner());
        self.sleepers.fetch_add(1, Ordering::SeqCst);
        while !ready() {
            guard = match self.wake.wait_timeout(guard, PARK_TIMEOUT) {
                Ok((g, _)) => g,
                Err(p) => p.into_inner().0,
            };
        }
        self.sleepers.fetch_sub(1, Ordering::SeqCst);
    }

    /// Wake the parked helpers (after publishing a phase or finishing).
    fn wake_sleepers(&self) {
        if self.sleepers.load(Ordering::SeqCst) > 0 {
            let _guard = self.lock.lock().unwrap_or_else(|p| p.into_inner());
            self.wake.notify_all();
        }
    }
}

/// One round of waiting: `spin_loop` for the first [`SPIN_ROUNDS`], then `yield_now`.
#[inline]
fn backoff(round: &mut u32) {
    if *round < SPIN_ROUNDS {
        for _ in 0..16 {
            std::hint::spin_loop();
        }
    } else {
        std::thread::yield_now();
    }
    *round = round.saturating_add(1);
}

/// Phase word: tag (16 bits), next unit (24 bits), end of the part (24 bits).
fn pack(tag: u64, next: usize, end: usize) -> u64 {
    ((tag & TAG_MASK) << TAG_SHIFT) | ((next as u64) << INDEX_BITS) | end as u64
}

/// The units `0..units` of a phase over `len` items in units of `size`: item range of
/// unit `k`.
#[inline]
pub(crate) fn unit_range(k: usize, size: usize, len: usize) -> Range<usize> {
    let begin = k * size;
    begin..(begin + size).min(len)
}

/// A mutable slice shared by the members of a [`Team`], each writing the ranges of the
/// units it claimed (every unit is handed out once per phase, so the ranges are disjoint).
pub(crate) struct SharedSlice<'a, T> {
    ptr: *mut T,
    len: usize,
    _borrow: PhantomData<&'a mut [T]>,
}

// SAFETY: it hands out `&mut` to disjoint ranges only (see `range_mut`); T values move
// between threads like through `&mut [T]` split with `chunks_mut`.
unsafe impl<T: Send> Sync for SharedSlice<'_, T> {}
// SAFETY: as for `&mut [T]`.
unsafe impl<T: Send> Send for SharedSlice<'_, T> {}

impl<'a, T> SharedSlice<'a, T> {
    /// Share `s` for one phase.
    pub(crate) fn new(s: &'a mut [T]) -> Self {
        Self {
            ptr: s.as_mut_ptr(),
            len: s.len(),
            _borrow: PhantomData,
        }
    }

    /// The elements `r` (bounds-checked).
    ///
    /// # Safety
    /// No other reference to any element of `r` may be alive while the result is: call it
    /// only for the range of a unit the caller claimed, once.
    #[allow(clippy::mut_from_ref)]
    pub(crate) unsafe fn range_mut(&self, r: Range<usize>) -> &mut [T] {
        assert!(r.start <= r.end && r.end <= self.len, "range out of bounds");
        // SAFETY: in bounds (checked); exclusive by the caller's contract.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.add(r.start), r.end - r.start) }
    }

    /// The element `i` (bounds-checked), for passes over lists of distinct indices (local
    /// time stepping).
    ///
    /// # Safety
    /// No other reference to element `i` may be alive while the result is: every index is
    /// handed to one task once.
    #[allow(clippy::mut_from_ref)]
    #[inline(always)]
    pub(crate) unsafe fn get_mut(&self, i: usize) -> &mut T {
        assert!(i < self.len, "index out of bounds");
        // SAFETY: in bounds (checked); exclusive by the caller's contract.
        unsafe { &mut *self.ptr.add(i) }
    }

    /// The element `i` (bounds-checked), read while other tasks write other indices.
    ///
    /// # Safety
    /// No task may write element `i` while the result is alive.
    #[inline(always)]
    pub(crate) unsafe fn get(&self, i: usize) -> &T {
        assert!(i < self.len, "index out of bounds");
        // SAFETY: in bounds (checked); not written meanwhile by the caller's contract.
        unsafe { &*self.ptr.add(i) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicU32;

    /// Every unit of every phase runs exactly once, the phases are ordered (each phase reads
    /// what the previous one wrote, across units), for teams of 1, 2 and 4 in pools of as
    /// many threads, and for a team of 4 in a pool of 1 (the helpers cannot run during the
    /// step: the leader does all the work).
    #[test]
    fn every_unit_once_and_phases_ordered() {
        for (members, pool_threads) in [(1, 1), (2, 2), (4, 4), (4, 1), (2, 4)] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(pool_threads)
                .build()
                .unwrap();
            let team = Arc::new(Team::new(members));
            let n = 1000;
            let mut a = vec![0u64; n];
            let mut b = vec![0u64; n];
            let runs: Vec<AtomicU32> = (0..n).map(|_| AtomicU32::new(0)).collect();
            pool.install(|| {
                for step in 0..20u64 {
                    team.run(|team| {
                        for phase in 0..10u64 {
                            let size = 1 + (phase as usize * 37 + step as usize) % 97;
                            let units = n.div_ceil(size);
                            // phase: b[i] = a[n-1-i] + 1 (reads other units' items), a ← b
                            {
                                let out = SharedSlice::new(&mut b);
                                let a = &a;
                                let runs = &runs;
                                team.phase(units, &|k| {
                                    runs[k].fetch_add(1, Ordering::Relaxed);
                                    let r = unit_range(k, size, n);
                                    // SAFETY: unit k is handed out once
                                    let o = unsafe { out.range_mut(r.clone()) };
                                    for (o, i) in o.iter_mut().zip(r) {
                                        *o = a[n - 1 - i] + 1;
                                    }
                                });
                            }
                            for (k, r) in runs.iter().enumerate() {
                                let want = u32::from(k < units);
                                assert_eq!(r.swap(0, Ordering::Relaxed), want, "unit {k}");
                            }
                            a.copy_from_slice(&b);
                        }
                    });
                }
            });
            // 200 phases, each adding one
            assert!(a.iter().all(|&x| x == 200), "{members} members");
        }
    }

    /// A job panicking in one unit (on whichever member runs it) does not hang the team:
    /// the other units still run (teams of 2 and 4), and the panic reaches the caller.
    #[test]
    fn unit_panic_propagates() {
        for threads in [1, 2, 4] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let team = Arc::new(Team::new(threads));
            let ran = AtomicU32::new(0);
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                pool.install(|| {
                    team.run(|team| {
                        team.phase(40, &|k| {
                            ran.fetch_add(1, Ordering::Relaxed);
                            assert!(k != 7, "unit 7 fails");
                        });
                    })
                })
            }));
            assert!(r.is_err(), "{threads} threads");
            // a team of one runs inline and stops at the panic, like a serial loop
            let want = if threads == 1 { 8 } else { 40 };
            assert_eq!(ran.load(Ordering::Relaxed), want, "{threads} threads");
        }
    }

    /// A panicking leader does not hang the helpers: the panic reaches the caller.
    #[test]
    fn leader_panic_propagates() {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let team = Arc::new(Team::new(2));
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            pool.install(|| {
                team.run(|team| {
                    team.phase(4, &|_| {});
                    panic!("leader fails");
                })
            })
        }));
        assert!(r.is_err());
    }
}
