//! When the per-tet, per-vertex and per-row loops run in parallel.
//!
//! Every loop that runs in parallel only on large inputs is written once, as a rayon iterator,
//! and given [`min_len`] (the coarse space's loops, which exist only on large meshes, run in
//! parallel whenever there is more than one worker thread): below
//! [`PAR_MIN`] items the iterator is never split, so it runs whole on the calling thread; above,
//! rayon splits it into pieces of at least the loop's grain. The results do not depend on the
//! split: each item is written by one closure call, and sums go through fixed chunks
//! ([`crate::linalg::sparse::chunked_sum`]).

/// Below this many items a loop runs on the calling thread.
pub(crate) const PAR_MIN: usize = 2048;

/// The `with_min_len` of a loop over `n` items with parallel grain `grain`.
#[inline]
pub(crate) fn min_len(n: usize, grain: usize) -> usize {
    min_len_from(n, PAR_MIN, grain)
}

/// As [`min_len`], parallel from `from` items on. With one worker thread every loop runs on
/// the calling thread: splitting it would only hand it to the pool's one thread and wait.
#[inline]
pub(crate) fn min_len_from(n: usize, from: usize, grain: usize) -> usize {
    if n >= from && rayon::current_num_threads() > 1 {
        grain
    } else {
        usize::MAX
    }
}

/// The `with_min_len` of a loop that runs in parallel at any size (with more than one worker).
#[inline]
pub(crate) fn grain(grain: usize) -> usize {
    min_len_from(1, 0, grain)
}

/// Makes faer run its factorisations and solves on the calling thread, so that their results
/// (and everything downstream) do not depend on the number of worker threads.
pub(crate) fn sequential_faer() {
    if faer::get_global_parallelism() != faer::Par::Seq {
        faer::set_global_parallelism(faer::Par::Seq);
    }
}

/// Runs `f` on a pool of `threads` worker threads (when `None`, rayon's default:
/// `RAYON_NUM_THREADS` if set, else all cores), on one of the workers itself, and returns what it
/// returns.
///
/// A step taken on a worker hands the pieces of its parallel stages to the other workers
/// directly and takes part in them. A step taken on any other thread sends each parallel stage
/// into the pool and sleeps until it is done: two wake-ups per stage, and a step has dozens of
/// stages (several per CG iteration). On a busy 2-core VM, two threads stepped the 12,960-tet
/// benchmark beam in 7.9–8.9 ms that way and in 5.7–5.9 ms on a worker. With one thread, the
/// stages run whole on the worker, in order. A thread outside the pool that calls into the core
/// meanwhile uses rayon's global pool.
pub fn on_workers<R: Send>(
    threads: Option<usize>,
    f: impl FnOnce() -> R + Send,
) -> Result<R, rayon::ThreadPoolBuildError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .thread_name(|i| format!("ductile-worker-{i}"))
        .build()?;
    Ok(pool.install(f))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn on_workers_runs_on_a_worker_of_a_pool_of_the_given_size() {
        for n in [1, 3] {
            let (threads, index) = on_workers(Some(n), || {
                (rayon::current_num_threads(), rayon::current_thread_index())
            })
            .unwrap();
            assert_eq!(threads, n);
            assert!(index.is_some_and(|i| i < n), "ran on {index:?}");
        }
        // With one thread, loops are not split; with more, large ones are.
        assert_eq!(on_workers(Some(1), || min_len(1 << 20, 64)).unwrap(), usize::MAX);
        assert_eq!(on_workers(Some(2), || min_len(1 << 20, 64)).unwrap(), 64);
    }
}
