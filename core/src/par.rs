//! When the per-tet, per-vertex and per-row loops run in parallel.
//!
//! Every loop that runs in parallel only on large inputs is written once, as a rayon iterator,
//! and given [`min_len`] (the coarse space's loops, which exist only on large meshes, always
//! run in parallel): below
//! [`PAR_MIN`] items the iterator is never split, so it runs whole on the calling thread; above,
//! rayon splits it into pieces of at least the loop's grain. The results do not depend on the
//! split: each item is written by one closure call, and sums go through fixed chunks
//! ([`crate::sparse::chunked_sum`]).

/// Below this many items a loop runs on the calling thread.
pub(crate) const PAR_MIN: usize = 2048;

/// The `with_min_len` of a loop over `n` items with parallel grain `grain`.
#[inline]
pub(crate) fn min_len(n: usize, grain: usize) -> usize {
    min_len_from(n, PAR_MIN, grain)
}

/// As [`min_len`], parallel from `from` items on.
#[inline]
pub(crate) fn min_len_from(n: usize, from: usize, grain: usize) -> usize {
    if n >= from { grain } else { usize::MAX }
}

/// Makes faer run its factorisations and solves on the calling thread, so that their results
/// (and everything downstream) do not depend on the number of worker threads.
pub(crate) fn sequential_faer() {
    if faer::get_global_parallelism() != faer::Par::Seq {
        faer::set_global_parallelism(faer::Par::Seq);
    }
}
