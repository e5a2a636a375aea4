//! Timing of the blocking calls: [`Timed`] (device time between timestamps around the
//! dispatches, and the wall time of the whole call; made by [`super::run::timed`]) and the
//! timestamp queries behind it.

use std::time::Duration;

use ash::vk;

use super::device::Device;
use super::pending::Retired;
use super::usage::Kind;
use crate::error::{vk_error, Result};

/// A result with the time it took.
#[derive(Clone, Debug, PartialEq)]
pub struct Timed<T> {
    /// The result.
    pub value: T,
    /// Time between the timestamps written before and after the dispatches, summed over
    /// chunks; `None` where the queue has no timestamps. Host packing and reading are not
    /// included; on the staging path the start timestamp (`TOP_OF_PIPE`) may precede the end of
    /// the upload copies, so part of them can be counted.
    pub device_time: Option<Duration>,
    /// Wall time of the whole call, end to end: checking and packing the inputs, allocating
    /// and uploading, the dispatches, reading back and checking the outputs.
    pub wall_time: Duration,
}

/// Two timestamp queries around a chunk's dispatches, and their sum over chunks.
pub(crate) struct Timer<'a> {
    dev: &'a Device,
    pool: vk::QueryPool,
    total: Duration,
}

impl<'a> Timer<'a> {
    /// `None` where the queue has no timestamps.
    pub(crate) fn new(dev: &'a Device) -> Result<Option<Self>> {
        if dev.info().timestamp_valid_bits == 0 {
            return Ok(None);
        }
        let info = vk::QueryPoolCreateInfo::default()
            .query_type(vk::QueryType::TIMESTAMP)
            .query_count(2);
        dev.fault("vkCreateQueryPool")?;
        // SAFETY: valid device; destroyed in Drop.
        let pool = unsafe { dev.raw().create_query_pool(&info, None) }
            .map_err(vk_error("vkCreateQueryPool"))?;
        dev.count_live(Kind::QueryPool);
        Ok(Some(Self {
            dev,
            pool,
            total: Duration::ZERO,
        }))
    }

    /// Records the reset of both queries, the start timestamp and an execution barrier after
    /// it. The barrier costs a real GPU nothing (nothing runs yet) and makes lavapipe write the
    /// timestamp before the dispatches: it writes a timestamp at its next flush, and flushes at
    /// a barrier or a later timestamp; without the barrier the start timestamp would be taken
    /// after the dispatches ran (device time 10³–10⁴ times too short).
    pub(crate) fn begin(&self, cmd: vk::CommandBuffer) {
        // SAFETY: `cmd` is recording; the pool has 2 queries, reset before they are written.
        unsafe {
            let device = self.dev.raw();
            device.cmd_reset_query_pool(cmd, self.pool, 0, 2);
            device.cmd_write_timestamp(cmd, vk::PipelineStageFlags::TOP_OF_PIPE, self.pool, 0);
            device.cmd_pipeline_barrier(
                cmd,
                vk::PipelineStageFlags::TOP_OF_PIPE,
                vk::PipelineStageFlags::COMPUTE_SHADER,
                vk::DependencyFlags::empty(),
                &[],
                &[],
                &[],
            );
        }
    }

    /// Records the end timestamp.
    pub(crate) fn end(&self, cmd: vk::CommandBuffer) {
        // SAFETY: as in `begin`.
        unsafe {
            self.dev.raw().cmd_write_timestamp(
                cmd,
                vk::PipelineStageFlags::BOTTOM_OF_PIPE,
                self.pool,
                1,
            );
        }
    }

    /// Adds the time between the two timestamps to the total (the submission must have
    /// completed).
    pub(crate) fn add(&mut self) -> Result<()> {
        let mut ticks = [0u64; 2];
        // SAFETY: both queries were written by a completed submission.
        unsafe {
            self.dev.raw().get_query_pool_results(
                self.pool,
                0,
                &mut ticks,
                vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
            )
        }
        .map_err(vk_error("vkGetQueryPoolResults"))?;
        let info = self.dev.info();
        let bits = info.timestamp_valid_bits;
        let mask = if bits >= 64 {
            u64::MAX
        } else {
            (1u64 << bits) - 1
        };
        let dt = (ticks[1] & mask).wrapping_sub(ticks[0] & mask) & mask;
        let ns = dt as f64 * f64::from(info.timestamp_period_ns);
        self.total += Duration::from_nanos(ns as u64);
        Ok(())
    }

    /// The summed device time.
    pub(crate) fn total(&self) -> Duration {
        self.total
    }
}

impl Drop for Timer<'_> {
    fn drop(&mut self) {
        // Created in `new`; every submission using it has completed or is pending.
        self.dev.retire(Retired::QueryPool(self.pool));
    }
}
