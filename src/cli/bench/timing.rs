//! How `asg bench` times things: a warm thread pool whose passes write into preallocated
//! outputs (CPU rows), wall time around the blocking call plus the device's timestamps (GPU rows),
//! and a memory-bandwidth probe on the same pool (the roofline of the memory-bound rows).

use std::hint::black_box;
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result};
use asg::gpu::Timed;
use indicatif::ProgressBar;
use rayon::prelude::*;

/// Throughput of one batch: best and median of the timed runs, elements per second.
#[derive(Clone, Copy, Debug, Default)]
pub struct Throughput {
    /// Best run.
    pub best: f64,
    /// Median run.
    pub median: f64,
}

impl Throughput {
    /// Elements per second of `n` elements in each of `times` (`None` for no runs).
    pub fn of(n: usize, times: &[Duration]) -> Option<Self> {
        let mut eps: Vec<f64> = times
            .iter()
            .map(|t| n as f64 / t.as_secs_f64().max(1e-12))
            .collect();
        if eps.is_empty() {
            return None;
        }
        eps.sort_by(f64::total_cmp);
        Some(Self {
            best: eps[eps.len() - 1],
            median: eps[eps.len() / 2],
        })
    }
}

/// The CPU rows' thread pool: built once, warmed before the first timed pass, so no row pays
/// for spawning threads.
pub struct Pool {
    pool: rayon::ThreadPool,
}

/// Elements one pool task handles at least (keeps the per-task overhead off cheap kernels).
const MIN_TASK: usize = 1 << 10;

impl Pool {
    /// A pool of `threads` workers, warmed by one pass.
    pub fn new(threads: usize) -> Result<Self> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads.max(1))
            .thread_name(|i| format!("asg-bench-{i}"))
            .build()
            .context("cannot start the bench's thread pool")?;
        let p = Self { pool };
        let mut warm = vec![0u64; 1 << 16];
        p.map_into(&vec![1u64; warm.len()], &mut warm, &|x| x + 1);
        black_box(&warm);
        Ok(p)
    }

    /// The pool's workers.
    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// `out[i] = f(&xs[i])` on the pool (the timed form: `out` is allocated by the caller).
    pub fn map_into<I: Sync, O: Send>(
        &self,
        xs: &[I],
        out: &mut [O],
        f: &(impl Fn(&I) -> O + Sync),
    ) {
        assert_eq!(xs.len(), out.len(), "map_into: output length");
        self.pool.install(|| {
            out.par_iter_mut()
                .zip(xs.par_iter())
                .with_min_len(MIN_TASK)
                .for_each(|(o, x)| *o = f(x));
        });
    }

    /// `f(x)` for every `x`, into a new vector (the untimed form, for the error sample).
    pub fn map<I: Sync, O: Send>(&self, xs: &[I], f: &(impl Fn(&I) -> O + Sync)) -> Vec<O> {
        self.pool.install(|| xs.par_iter().map(f).collect())
    }

    /// `f(i)` for `i` in `0..n`, one index per task (the uneven cost of reference quadratures),
    /// ticking `pb` once per index.
    pub fn indexed<O: Send>(
        &self,
        n: usize,
        pb: &ProgressBar,
        f: &(impl Fn(usize) -> O + Sync),
    ) -> Vec<O> {
        self.pool.install(|| {
            (0..n)
                .into_par_iter()
                .with_max_len(1)
                .map(|i| {
                    let o = f(i);
                    pb.inc(1);
                    o
                })
                .collect()
        })
    }

    /// Runs `f` on the pool (for kernels that split their own work with rayon).
    pub fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        self.pool.install(f)
    }
}

/// Runs `f` once to warm up, then `runs` times, returning the timed durations.
pub fn time_runs(runs: usize, mut f: impl FnMut()) -> Vec<Duration> {
    f();
    (0..runs)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed()
        })
        .collect()
}

/// The two times of a GPU row: wall time around the blocking call (end to end: packing,
/// upload, dispatch, wait, readback) and the device timestamps around the dispatches.
#[derive(Clone, Debug, Default)]
pub struct GpuTimes {
    /// End-to-end wall times of the timed runs.
    pub wall: Vec<Duration>,
    /// Device times of the timed runs (empty where the queue has no timestamps).
    pub device: Vec<Duration>,
}

impl GpuTimes {
    /// Times `call` once untimed, then `runs` times; the first error ends the measurement.
    pub fn measure<T>(
        runs: usize,
        mut call: impl FnMut() -> asg::Result<Timed<T>>,
    ) -> asg::Result<Self> {
        black_box(call()?);
        let mut times = Self::default();
        for _ in 0..runs {
            times.push(&mut call)?;
        }
        Ok(times)
    }

    /// One timed run of `call`, appended.
    pub fn push<T>(&mut self, call: impl FnOnce() -> asg::Result<Timed<T>>) -> asg::Result<()> {
        let t = Instant::now();
        let r = call()?;
        self.wall.push(t.elapsed());
        self.device.extend(r.device_time);
        black_box(r.value);
        Ok(())
    }
}

/// Memory bandwidth (bytes per second, read + write counted) of a copy between two buffers of
/// `bytes` each, best of `runs`: on one thread, and split over the whole pool.
#[derive(Clone, Copy, Debug)]
pub struct Bandwidth {
    /// Buffer size, bytes.
    pub bytes: usize,
    /// One thread (`copy_from_slice`).
    pub one_thread: f64,
    /// Every pool thread copying its own contiguous part.
    pub all_threads: f64,
}

impl Bandwidth {
    /// Measures both probes.
    pub fn probe(pool: &Pool, bytes: usize, runs: usize) -> Self {
        let n = (bytes / 8).max(1);
        let src: Vec<u64> = (0..n as u64).collect();
        let mut dst = vec![0u64; n];
        let moved = 2.0 * (n * 8) as f64;
        let rate = |t: Vec<Duration>| {
            let best = t.iter().min().copied().unwrap_or_default();
            moved / best.as_secs_f64().max(1e-12)
        };
        let one_thread = rate(time_runs(runs, || {
            dst.copy_from_slice(black_box(&src));
            black_box(&mut dst);
        }));
        let chunk = n.div_ceil(pool.threads());
        let all_threads = rate(time_runs(runs, || {
            pool.install(|| {
                dst.par_chunks_mut(chunk)
                    .zip(src.par_chunks(chunk))
                    .for_each(|(d, s)| d.copy_from_slice(black_box(s)));
            });
            black_box(&mut dst);
        }));
        Self {
            bytes: n * 8,
            one_thread,
            all_threads,
        }
    }
}
