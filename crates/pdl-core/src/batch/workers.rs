//! The study engine's worker threads: one rayon pool of the requested size, and an ordered
//! parallel map over it, so every parallel user of the engine (a study's chunks, a fit's
//! Jacobian) gets the same thread control and results in index order whatever the thread count.

use rayon::prelude::*;

/// The worker threads of a study could not be started (the system refused them).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("cannot start the worker threads: {0}")]
pub struct ThreadsError(pub String);

/// A pool of `jobs` worker threads, or the calling thread alone when `jobs` is 1 (the same
/// code then runs serially, so a one-job run is the reference of a many-job one).
pub struct Workers {
    pool: Option<rayon::ThreadPool>,
    jobs: usize,
}

impl std::fmt::Debug for Workers {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Workers({})", self.jobs)
    }
}

impl Workers {
    /// Start `jobs` threads (0 is taken as 1).
    pub fn new(jobs: usize) -> Result<Workers, ThreadsError> {
        let jobs = jobs.max(1);
        let pool = if jobs > 1 {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(jobs).build();
            Some(pool.map_err(|e| ThreadsError(e.to_string()))?)
        } else {
            None
        };
        Ok(Workers { pool, jobs })
    }

    /// Number of threads.
    pub fn jobs(&self) -> usize {
        self.jobs
    }

    /// `f` of every piece of `range` cut into pieces of `size` (the last may be shorter),
    /// computed in parallel, its results concatenated in index order: for work that is cheaper
    /// many indices at a time (runs in SIMD lanes).
    pub fn map_pieces<T, F>(&self, range: std::ops::Range<u64>, size: u64, f: F) -> Vec<T>
    where
        T: Send,
        F: Fn(std::ops::Range<u64>) -> Vec<T> + Sync + Send,
    {
        let size = size.max(1);
        let pieces = range.end.saturating_sub(range.start).div_ceil(size);
        let piece = |k: u64| {
            let start = range.start + k * size;
            f(start..(start + size).min(range.end))
        };
        let parts: Vec<Vec<T>> = self.map(0..pieces, piece);
        parts.into_iter().flatten().collect()
    }

    /// `f` of every index in `range`, computed in parallel, returned in index order.
    pub fn map<T, F>(&self, range: std::ops::Range<u64>, f: F) -> Vec<T>
    where
        T: Send,
        F: Fn(u64) -> T + Sync + Send,
    {
        match &self.pool {
            // One index per job: rayon's adaptive splitting stops halving after about
            // log2(threads) splits, so a chunk's last job could be a quarter of it and the
            // other threads idled for it (50-100 ms of every 250 ms chunk on 2 threads,
            // BENCHMARKS.md "Chunk tails"); an index here is a piece of a study's runs, milliseconds.
            Some(pool) => {
                let (start, n) = (range.start, range.end.saturating_sub(range.start));
                let n = usize::try_from(n).expect("a range of indices that fits in memory");
                pool.install(|| {
                    (0..n)
                        .into_par_iter()
                        .with_max_len(1)
                        .map(|i| f(start + i as u64))
                        .collect()
                })
            }
            None => range.map(f).collect(),
        }
    }
}
