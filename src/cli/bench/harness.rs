//! The harness's shared vocabulary: backends, table rows, run sizes and the run's state.
//! A leaf of `bench`: the stages (operators, peers, shading, output, plot) import it and
//! `bench.rs` re-exports it; it imports none of them.

use asg::bulk::Bulk;
use asg::gpu::Context;
use indicatif::ProgressBar;

use super::timing::{Pool, Throughput};

/// A backend of the table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    /// The library's Rust math in f64 on the warm pool.
    CpuF64,
    /// The library's Rust math in f32 on the warm pool.
    CpuF32,
    /// A peer: the plain scalar f32 loop a user would write, on the same pool ([`super::peers`]).
    Plain,
    /// The library's bulk (batch, SIMD) CPU paths, `asg::bulk`, on the run's instruction set
    /// ([`super::measure::Operator::bulk`], and the bulk-size rows).
    CpuBulk,
    /// The Vulkan kernels (f32).
    Gpu,
}

impl Backend {
    /// The backend's name in the table and the CSV.
    pub fn name(self) -> &'static str {
        match self {
            Backend::CpuF64 => "cpu-f64",
            Backend::CpuF32 => "cpu-f32",
            Backend::Plain => "plain-f32",
            Backend::CpuBulk => "cpu-bulk-f32",
            Backend::Gpu => "gpu-f32",
        }
    }
}

/// One row of the table: an operator, method and backend.
#[derive(Clone, Debug)]
pub struct Row {
    /// The operator (or bulk workload).
    pub op: String,
    /// The method ("-" where the operator has one, "plain loop" for the peers).
    pub method: String,
    /// The backend.
    pub backend: Backend,
    /// Inputs of the error sample.
    pub samples: usize,
    /// Inputs without a finite answer.
    pub failed: usize,
    /// Median error over the finite answers (NaN when there is none).
    pub median_err: f64,
    /// Maximum error over the finite answers.
    pub max_err: f64,
    /// Elements of the throughput batch.
    pub batch: usize,
    /// Wall-time throughput (CPU: a pass of the warm pool; GPU: the blocking call end to end).
    pub wall: Option<Throughput>,
    /// Device throughput from the GPU timestamps (GPU rows only).
    pub device: Option<Throughput>,
}

impl Row {
    /// Nanoseconds per element: device time where there is one, else wall time (best run).
    pub fn ns_per_element(&self) -> Option<f64> {
        self.device
            .or(self.wall)
            .map(|t| 1e9 / t.best)
            .filter(|x| x.is_finite())
    }
}

/// The sizes of one run.
#[derive(Clone, Copy)]
pub struct Config {
    pub(super) samples: usize,
    pub(super) batch: usize,
    pub(super) runs: usize,
}

/// The state of one run: sizes, pool, device, bulk kernels, progress, rows so far.
pub struct Harness {
    pub(super) cfg: Config,
    pub(super) pool: Pool,
    pub(super) gpu: Option<Context>,
    /// The library's bulk CPU kernels on the run's instruction set (`--isa`).
    pub(super) bulk: Bulk,
    pub(super) pb: ProgressBar,
    pub(super) rows: Vec<Row>,
}
