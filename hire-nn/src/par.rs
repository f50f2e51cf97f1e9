//! Two-way fork-join for the tape's large GEMMs, so that an idle core can take half of one.
//!
//! hire keeps every GEMM single-threaded (`RAYON_NUM_THREADS=1`, see the crate docs): a GEMM that
//! spreads over all cores collides with the reward modules training on the other core. Instead a
//! trainer runs its update on a pool of its own workers ([`Workers`]), one per `--threads`. A
//! large GEMM is always cut into the same two halves ([`crate::tape`]), and [`join`] offers the
//! second half to the pool: a worker with nothing to do takes it, and when none is free (the
//! other core trains a module) the caller runs both halves itself, with no waiting. The halves
//! write disjoint parts of the output and are cut the same way whatever the thread count, so a
//! seeded run gives the same bits with any number of workers.

/// Work of at least this many values is worth cutting in two for [`join`]: below it, the cost
/// of offering a half to another worker is a sizeable part of the work.
pub(crate) const PAR_MIN: usize = 1 << 16;

/// Run `a` and `b`, side by side when this thread is a worker of a pool of two or more threads
/// (rayon's work stealing: `b` runs here unless an idle worker took it first), else one after
/// the other.
pub fn join<A, B>(a: A, b: B)
where
    A: FnOnce() + Send,
    B: FnOnce() + Send,
{
    if rayon::current_thread_index().is_some() && rayon::current_num_threads() > 1 {
        rayon::join(a, b);
    } else {
        a();
        b();
    }
}

/// A pool of `n` worker threads for one trainer (no pool for `n = 1`: everything runs on the
/// caller): [`Workers::run`] runs a closure on one of them, so the [`join`]s inside can use the
/// others.
#[derive(Debug)]
pub struct Workers(Option<rayon::ThreadPool>);

impl Workers {
    /// `n` workers (named `hire-0`, `hire-1`, ...); with `n <= 1` everything runs on the caller.
    pub fn new(n: usize) -> hire_core::Result<Self> {
        if n <= 1 {
            return Ok(Workers(None));
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .thread_name(|i| format!("hire-{i}"))
            .build()
            .map(|p| Workers(Some(p)))
            .map_err(|e| hire_core::Error::backend(format!("cannot start {n} worker threads: {e}")))
    }

    /// `f` on a worker of this pool (on the caller with one worker).
    pub fn run<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        match &self.0 {
            Some(p) => p.install(f),
            None => f(),
        }
    }
}
