//! A fixed team of threads for the network's passes, fused and batched: the caller runs
//! share 0 of a job itself and helper threads run the others, waking by spinning on a counter
//! instead of sleeping. The process has one team ([`with_team`]), so however many workspaces
//! and fused passes a training run keeps, one set of helpers spins.
//!
//! Why not rayon here: on the smoke step (0.6 ms) a rayon region from the main thread cost
//! about 100 µs (measured: the second worker started 20–45 µs after the region, and the main
//! thread resumed 60–100 µs after the last worker finished), because both hand-offs go
//! through a futex and a sleeping vCPU of this VM takes that long to wake. Here the helpers
//! spin after each job for [`SPIN_HARD`], then keep checking but yield their core until
//! [`SPIN`] (steps come back-to-back in training), then park; the caller spins while it
//! waits for them. A parked helper is woken through a condition variable.
//! The rest of the crate keeps rayon.
//!
//! The job is a borrowed closure, shared with the helpers through a raw pointer whose
//! lifetime the type system cannot see; [`Team::run`] does not return, nor unwind, before
//! every helper has finished with it, which is what makes that sound.

use std::cell::Cell;
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering::SeqCst};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long a helper spins for its next job before it parks. Longer than the gap between two
/// fused passes of a training step (sampling, Adam, the batched terms), short enough that a
/// finished run leaves no core busy for long.
pub const SPIN: Duration = Duration::from_millis(2);

/// The first part of [`SPIN`], spent in a pure spin loop; after it a helper yields its core
/// between checks. Covers the gap between passes of the benchmark's step (sampling and Adam,
/// about 20 µs).
pub const SPIN_HARD: Duration = Duration::from_micros(200);

type Job = dyn Fn(usize) + Sync;

/// The process's team, as large as the largest pass so far needed.
static SHARED: Mutex<Option<Team>> = Mutex::new(None);

thread_local! {
    /// This thread runs a share of the shared team's job (a helper, or a caller inside
    /// [`with_team`]): a pass started here must not wait for the team.
    static IN_TEAM: Cell<bool> = const { Cell::new(false) };
}

/// Runs `f` with the process's one team, of at least `threads` (created, or re-created
/// larger, on demand: a pass over fewer threads leaves the others idle rather than
/// restarting the team). Passes never nest in the engine; one started from inside a share runs
/// its shares on the calling thread, which gives the same results (the shares are the
/// same), and so does a team of one. Callers on other threads wait their turn.
pub fn with_team<R>(threads: usize, f: impl FnOnce(&mut Team) -> R) -> R {
    if threads <= 1 || IN_TEAM.get() {
        return f(&mut Team::inline(threads));
    }
    let mut slot = lock(&SHARED);
    if slot.as_ref().is_none_or(|t| t.size() < threads) {
        *slot = None; // the old helpers quit before new ones start
        *slot = Some(Team::new(threads));
    }
    let team = slot.as_mut().expect("just set");
    IN_TEAM.set(true);
    let r = catch_unwind(AssertUnwindSafe(|| f(team)));
    IN_TEAM.set(false);
    r.unwrap_or_else(|p| resume_unwind(p))
}

/// Threads that run shares of one job at a time.
pub struct Team {
    /// What the helpers share (none for an inline team, which has no helpers).
    shared: Option<Arc<Shared>>,
    helpers: Vec<JoinHandle<()>>,
    /// Shares per job; the caller runs those no helper could be started for.
    size: usize,
}

struct Shared {
    /// Bumped once per job (and once to quit).
    epoch: AtomicU64,
    /// The current job, valid while a job of the current epoch runs.
    job: Mutex<Option<JobPtr>>,
    /// Helpers done with the current job.
    done: AtomicUsize,
    /// A helper's share panicked.
    panicked: Mutex<Option<Box<dyn std::any::Any + Send>>>,
    /// Helpers parked (or about to park) on `wake`.
    parked: AtomicUsize,
    lock: Mutex<()>,
    wake: Condvar,
    quit: AtomicBool,
}

impl Shared {
    fn new() -> Shared {
        Shared {
            epoch: AtomicU64::new(0),
            job: Mutex::new(None),
            done: AtomicUsize::new(0),
            panicked: Mutex::new(None),
            parked: AtomicUsize::new(0),
            lock: Mutex::new(()),
            wake: Condvar::new(),
            quit: AtomicBool::new(false),
        }
    }
}

/// The job's fat pointer with its lifetime erased.
#[derive(Clone, Copy)]
struct JobPtr(*const Job);
// SAFETY: the pointee is `Sync`, and `Team::run` keeps it alive while helpers use it.
unsafe impl Send for JobPtr {}

impl std::fmt::Debug for Team {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Team({} threads)", self.size())
    }
}

impl Team {
    /// A team of `threads` (the caller counts as one, so `threads - 1` helpers are spawned).
    /// If the system refuses a thread, the caller runs that share itself after its own: the
    /// shares, and so the results, stay the same.
    pub fn new(threads: usize) -> Team {
        let shared = Arc::new(Shared::new());
        let size = threads.max(1);
        let mut helpers = vec![];
        for index in 1..size {
            let shared = Arc::clone(&shared);
            let spawned = std::thread::Builder::new()
                .name(format!("talus-team-{index}"))
                .spawn(move || helper(&shared, index));
            match spawned {
                Ok(h) => helpers.push(h),
                Err(_) => break,
            }
        }
        Team {
            shared: Some(shared),
            helpers,
            size,
        }
    }

    /// A team of `threads` shares without helpers: the caller runs every share in turn. It
    /// allocates nothing (a pass on one thread must not).
    pub fn inline(threads: usize) -> Team {
        Team {
            shared: None,
            helpers: vec![],
            size: threads.max(1),
        }
    }

    /// Number of shares of a job (threads, the caller included).
    pub fn size(&self) -> usize {
        self.size
    }

    /// Runs `job(t)` for every t in 0..size(), t = 0 on the calling thread, t ≥ 1 on the
    /// helpers, and returns when all have finished (`&mut`: one job at a time). A panic in any share is re-raised here, after all have finished.
    pub fn run(&mut self, job: &(dyn Fn(usize) + Sync)) {
        let caller_runs = |job: &(dyn Fn(usize) + Sync)| {
            job(0);
            (self.helpers.len() + 1..self.size).for_each(job);
        };
        let Some(s) = self.shared.as_deref().filter(|_| !self.helpers.is_empty()) else {
            caller_runs(job);
            return;
        };
        // SAFETY (lifetime erasure): helpers dereference the pointer only between the epoch
        // bump below and their `done` increment, and this function waits for every `done`
        // before it returns or unwinds.
        let ptr =
            unsafe { std::mem::transmute::<*const (dyn Fn(usize) + Sync + '_), *const Job>(job) };
        *lock(&s.job) = Some(JobPtr(ptr));
        s.done.store(0, SeqCst);
        s.epoch.fetch_add(1, SeqCst);
        if s.parked.load(SeqCst) > 0 {
            let _guard = lock(&s.lock);
            s.wake.notify_all();
        }
        let mine = catch_unwind(AssertUnwindSafe(|| caller_runs(job)));
        while s.done.load(SeqCst) < self.helpers.len() {
            std::hint::spin_loop();
        }
        *lock(&s.job) = None;
        if let Err(p) = mine {
            resume_unwind(p);
        }
        let theirs = lock(&s.panicked).take();
        if let Some(p) = theirs {
            resume_unwind(p);
        }
    }
}

impl Team {
    /// Runs `f(t, &mut a[t])` for every element of `a`, one share each, as [`Team::run`]
    /// (the team's other shares do nothing).
    ///
    /// Panics if `a` has more elements than the team has threads.
    pub fn run_each<A: Send>(&mut self, a: &mut [A], f: impl Fn(usize, &mut A) + Sync) {
        let n = a.len();
        assert!(n <= self.size(), "one thread per element");
        let pa = Disjoint(a.as_mut_ptr());
        self.run(&|t| {
            if t < n {
                // SAFETY: t < n = len, and share t is the only one that touches element t.
                f(t, unsafe { &mut *pa.at(t) })
            }
        });
    }

    /// Runs `f(t, &mut a[t], &mut b[t])` for every element of `a`, one share each, as
    /// [`Team::run_each`].
    ///
    /// Panics if `a` has more elements than the team has threads, or `b` fewer than `a`.
    pub fn run_with<A: Send, B: Send>(
        &mut self,
        a: &mut [A],
        b: &mut [B],
        f: impl Fn(usize, &mut A, &mut B) + Sync,
    ) {
        let n = a.len();
        assert!(n <= self.size() && b.len() >= n, "one thread per element");
        let (pa, pb) = (Disjoint(a.as_mut_ptr()), Disjoint(b.as_mut_ptr()));
        self.run(&|t| {
            if t < n {
                // SAFETY: t < n ≤ both lengths, and share t is the only one that touches
                // element t; the slices are borrowed mutably for the whole run.
                let (ea, eb) = unsafe { (&mut *pa.at(t), &mut *pb.at(t)) };
                f(t, ea, eb)
            }
        });
    }
}

/// A slice's base pointer, handed to the shares of one job; each share uses its own index.
struct Disjoint<T>(*mut T);
// SAFETY: shares touch disjoint elements (see `Team::run_with`), and T is Send.
unsafe impl<T: Send> Sync for Disjoint<T> {}
impl<T> Disjoint<T> {
    fn at(&self, i: usize) -> *mut T {
        // SAFETY: callers pass i < the slice's length.
        unsafe { self.0.add(i) }
    }
}

impl Drop for Team {
    fn drop(&mut self) {
        let Some(s) = self.shared.as_deref() else {
            return;
        };
        s.quit.store(true, SeqCst);
        s.epoch.fetch_add(1, SeqCst);
        {
            let _guard = lock(&s.lock);
            s.wake.notify_all();
        }
        for h in self.helpers.drain(..) {
            let _ = h.join();
        }
    }
}

/// Locks `m`; no code holding one of the team's locks can panic, so poisoning carries no
/// meaning here.
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// A helper's loop: wait for a new epoch (spin, then park), run its share, report.
fn helper(s: &Shared, index: usize) {
    IN_TEAM.set(true);
    let mut seen = 0;
    loop {
        let start = Instant::now();
        let mut spins = 0u32;
        loop {
            let e = s.epoch.load(SeqCst);
            if e != seen {
                seen = e;
                break;
            }
            spins = spins.wrapping_add(1);
            if !spins.is_multiple_of(256) {
                std::hint::spin_loop();
                continue;
            }
            let waited = start.elapsed();
            if waited > SPIN {
                let mut guard = lock(&s.lock);
                s.parked.fetch_add(1, SeqCst);
                while s.epoch.load(SeqCst) == seen {
                    guard = s.wake.wait(guard).unwrap_or_else(|e| e.into_inner());
                }
                s.parked.fetch_sub(1, SeqCst);
            } else if waited > SPIN_HARD {
                // Let other runnable threads (rayon's, during the step's batched terms) have
                // this core; returns at once when there are none.
                std::thread::yield_now();
            }
        }
        if s.quit.load(SeqCst) {
            return;
        }
        let job = lock(&s.job).expect("a job for this epoch");
        // SAFETY: see `Team::run`; the job outlives this call.
        let r = catch_unwind(AssertUnwindSafe(|| unsafe { (*job.0)(index) }));
        if let Err(p) = r {
            *lock(&s.panicked) = Some(p);
        }
        s.done.fetch_add(1, SeqCst);
    }
}

/// The most threads a run may ask for: four per core, and at least 64. More only adds
/// helpers that spin for a core and buffers for each; an absurd count (10^8) would spend
/// minutes starting threads and gigabytes on their stacks before the first step.
pub fn thread_limit() -> usize {
    let cores = std::thread::available_parallelism().map_or(1, usize::from);
    (4 * cores).max(64)
}

/// A `--threads` count this process refuses.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ThreadsError {
    /// No threads at all.
    #[error("--threads must be at least 1")]
    Zero,
    /// More than [`thread_limit`].
    #[error(
        "--threads {asked} is more than a run may start here: at most {limit} (four per core of this machine, and at least 64)"
    )]
    TooMany {
        /// The count asked for.
        asked: usize,
        /// [`thread_limit`].
        limit: usize,
    },
}

/// `--threads n` checked against [`thread_limit`].
pub fn check_threads(n: usize) -> Result<(), ThreadsError> {
    let limit = thread_limit();
    match n {
        0 => Err(ThreadsError::Zero),
        n if n > limit => Err(ThreadsError::TooMany { asked: n, limit }),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shared team grows to the largest request and runs a smaller pass on part of it;
    /// a pass started inside a share runs inline instead of waiting for the team it is in.
    #[test]
    fn the_shared_team_serves_smaller_and_nested_passes() {
        let mut outer = vec![0usize; 3];
        with_team(3, |team| {
            assert!(team.size() >= 3);
            team.run_each(&mut outer, |t, v| {
                let mut inner = vec![0usize; 2];
                with_team(2, |nested| {
                    nested.run_each(&mut inner, |u, w| *w = 10 * t + u)
                });
                *v = inner.iter().sum::<usize>() + 1;
            });
        });
        assert_eq!(outer, vec![2, 22, 42]);
        let mut small = vec![0usize; 2];
        with_team(2, |team| {
            assert!(team.size() >= 3, "the team was not restarted smaller");
            team.run_each(&mut small, |t, v| *v = t + 1);
        });
        assert_eq!(small, vec![1, 2]);
    }

    #[test]
    fn every_share_runs_once_per_job() {
        let mut team = Team::new(3);
        let hits: Vec<AtomicUsize> = (0..3).map(|_| AtomicUsize::new(0)).collect();
        for _ in 0..1000 {
            team.run(&|t| {
                hits[t].fetch_add(1, SeqCst);
            });
        }
        for h in &hits {
            assert_eq!(h.load(SeqCst), 1000);
        }
    }

    #[test]
    fn run_with_hands_each_share_its_own_elements() {
        let mut team = Team::new(2);
        let mut a = vec![0usize; 2];
        let mut b = vec![String::new(), String::new()];
        for _ in 0..100 {
            team.run_with(&mut a, &mut b, |t, x, s| {
                *x += t + 1;
                s.push('.');
            });
        }
        assert_eq!(a, [100, 200]);
        assert!(b.iter().all(|s| s.len() == 100));
    }

    #[test]
    fn parked_helpers_wake() {
        let mut team = Team::new(2);
        let n = AtomicUsize::new(0);
        for _ in 0..3 {
            std::thread::sleep(SPIN * 3);
            team.run(&|_| {
                n.fetch_add(1, SeqCst);
            });
        }
        assert_eq!(n.load(SeqCst), 6);
    }

    #[test]
    fn a_helper_panic_reaches_the_caller_after_all_finish() {
        let mut team = Team::new(2);
        let finished = AtomicUsize::new(0);
        let r = catch_unwind(AssertUnwindSafe(|| {
            team.run(&|t| {
                if t == 1 {
                    panic!("share 1 fails");
                }
                std::thread::sleep(Duration::from_millis(5));
                finished.fetch_add(1, SeqCst);
            })
        }));
        assert!(r.is_err());
        assert_eq!(finished.load(SeqCst), 1);
        // The team still works afterwards.
        let n = AtomicUsize::new(0);
        team.run(&|_| {
            n.fetch_add(1, SeqCst);
        });
        assert_eq!(n.load(SeqCst), 2);
    }
}
