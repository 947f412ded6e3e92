//! Explicit parallelism. Every computing function takes a [`Threads`] value;
//! there is no hidden global setting.
//!
//! Work is split over *points*, and every point is computed by the same code
//! whatever the split, so results are bit-identical for any thread count.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

/// How many threads a computation may use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Threads {
    /// All logical cores (`std::thread::available_parallelism`).
    #[default]
    All,
    /// Exactly this many threads (`Count(1)` runs on the calling thread).
    Count(usize),
}

impl Threads {
    /// The number of threads this resolves to on this machine (at least 1).
    pub fn resolve(self) -> usize {
        match self {
            Threads::All => std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1),
            Threads::Count(n) => n.max(1),
        }
    }

    /// From the Python/CLI convention: `None` or `0` means all cores.
    pub fn from_option(n: Option<usize>) -> Self {
        match n {
            None | Some(0) => Threads::All,
            Some(n) => Threads::Count(n),
        }
    }
}

fn pool(n: usize) -> Arc<rayon::ThreadPool> {
    static POOLS: OnceLock<Mutex<HashMap<usize, Arc<rayon::ThreadPool>>>> = OnceLock::new();
    let map = POOLS.get_or_init(|| Mutex::new(HashMap::new()));
    let mut map = map.lock().unwrap_or_else(|e| e.into_inner());
    map.entry(n)
        .or_insert_with(|| {
            Arc::new(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .thread_name(|i| format!("ylm-{i}"))
                    .build()
                    .expect("failed to start ylm worker threads"),
            )
        })
        .clone()
}

/// Run `f(start, chunk)` over consecutive chunks of `items` (each `stride`
/// elements per item) on up to `threads` threads. `f` receives the index of
/// the first item of its chunk.
pub(crate) fn for_each_chunk<T: Send, F>(items: &mut [T], stride: usize, threads: Threads, f: F)
where
    F: Fn(usize, &mut [T]) + Send + Sync,
{
    let n_items = if stride == 0 { 0 } else { items.len() / stride };
    let nt = threads.resolve().min(n_items.max(1));
    if nt <= 1 || n_items < 2 {
        f(0, items);
        return;
    }
    // Several chunks per thread for load balance; the split never changes results.
    let per = n_items.div_ceil(nt * 8).max(1);
    let p = pool(nt);
    p.install(|| {
        use rayon::prelude::*;
        items
            .par_chunks_mut(per * stride)
            .enumerate()
            .for_each(|(c, chunk)| f(c * per, chunk));
    });
}

/// Like [`for_each_chunk`] but over two output arrays split in step.
pub(crate) fn for_each_chunk2<T: Send, U: Send, F>(
    a: &mut [T],
    stride_a: usize,
    b: &mut [U],
    stride_b: usize,
    threads: Threads,
    f: F,
) where
    F: Fn(usize, &mut [T], &mut [U]) + Send + Sync,
{
    let n_items = if stride_a == 0 { 0 } else { a.len() / stride_a };
    let nt = threads.resolve().min(n_items.max(1));
    if nt <= 1 || n_items < 2 {
        f(0, a, b);
        return;
    }
    let per = n_items.div_ceil(nt * 8).max(1);
    let p = pool(nt);
    p.install(|| {
        use rayon::prelude::*;
        a.par_chunks_mut(per * stride_a)
            .zip(b.par_chunks_mut(per * stride_b))
            .enumerate()
            .for_each(|(c, (ca, cb))| f(c * per, ca, cb));
    });
}

/// Run `f` inside the pool of `threads` threads, so that rayon parallel iterators in it use
/// exactly that many (a one-thread pool for `Count(1)`, never the global pool).
pub fn install<R: Send>(threads: Threads, f: impl FnOnce() -> R + Send) -> R {
    pool(threads.resolve()).install(f)
}

/// `f(k)` for every k in `0..n`, each exactly once, on `threads` threads of which the calling
/// thread is one: it starts on the items at once, while `threads − 1` helpers from the pool
/// take items as they wake (items handed out in order by one atomic counter). The results
/// come back in item order, so a caller that combines them in that order gets the same bits
/// for any thread count. On a machine whose idle CPUs take milliseconds to wake (a VM's
/// halted vCPUs), a short job no longer waits for a pool thread before it starts, as
/// [`install`] does.
pub fn map_indexed<R: Send>(n: usize, threads: Threads, f: impl Fn(usize) -> R + Sync) -> Vec<R> {
    let nt = threads.resolve().min(n);
    if nt <= 1 {
        return (0..n).map(f).collect();
    }
    let next = std::sync::atomic::AtomicUsize::new(0);
    let slots: Vec<Mutex<Option<R>>> = (0..n).map(|_| Mutex::new(None)).collect();
    let work = || loop {
        let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        if k >= n {
            break;
        }
        let r = f(k);
        *slots[k].lock().unwrap_or_else(|e| e.into_inner()) = Some(r);
    };
    pool(nt).in_place_scope(|s| {
        for _ in 1..nt {
            s.spawn(|_| work());
        }
        work();
    });
    slots
        .into_iter()
        .map(|c| c.into_inner().unwrap_or_else(|e| e.into_inner()).expect("every item was taken before the scope ended"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn map_indexed_calls_each_item_once_and_returns_them_in_order() {
        for threads in [Threads::Count(1), Threads::Count(2), Threads::Count(3), Threads::All] {
            for n in [0, 1, 2, 7, 100] {
                let calls: Vec<std::sync::atomic::AtomicUsize> = (0..n).map(|_| Default::default()).collect();
                let out = map_indexed(n, threads, |k| {
                    calls[k].fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    k * k
                });
                assert_eq!(out, (0..n).map(|k| k * k).collect::<Vec<_>>(), "{threads:?}, n = {n}");
                assert!(calls.iter().all(|c| c.load(std::sync::atomic::Ordering::Relaxed) == 1), "{threads:?}, n = {n}");
            }
        }
    }
}
