//! Spreads independent bands of image rows over a few scoped threads.
//!
//! The renderer's two passes (rasterise, then resolve colour, depth and noise) each work on
//! disjoint row bands, so a shared queue of bands is all the scheduling needed; `std::thread::scope`
//! keeps this free of extra dependencies. Results never depend on which thread ran a band.

use std::sync::{Mutex, PoisonError};

/// Runs `work` once per band on up to `threads` threads (the calling thread included). Bands are
/// taken from a shared queue in order, so uneven bands balance themselves. If a thread cannot be
/// spawned, the remaining threads (at least the caller) do its share.
pub(crate) fn for_each_band<B: Send>(bands: Vec<B>, threads: usize, work: impl Fn(B) + Sync) {
    let helpers = threads.min(bands.len()).saturating_sub(1);
    if helpers == 0 {
        bands.into_iter().for_each(work);
        return;
    }
    let queue = Mutex::new(bands.into_iter());
    let next = || queue.lock().unwrap_or_else(PoisonError::into_inner).next();
    let drain = || {
        while let Some(band) = next() {
            work(band);
        }
    };
    std::thread::scope(|scope| {
        for _ in 0..helpers {
            // A failed spawn only means less parallelism.
            let _ = std::thread::Builder::new()
                .name("sim-render".into())
                .spawn_scoped(scope, drain);
        }
        drain();
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    #[test]
    fn every_band_runs_exactly_once() {
        for threads in [0, 1, 2, 5] {
            let mut cells = [0u32; 37];
            let calls = AtomicUsize::new(0);
            for_each_band(cells.chunks_mut(4).collect(), threads, |band: &mut [u32]| {
                calls.fetch_add(1, Ordering::Relaxed);
                band.iter_mut().for_each(|c| *c += 1);
            });
            assert!(cells.iter().all(|&c| c == 1));
            assert_eq!(calls.load(Ordering::Relaxed), 10);
        }
    }
}
