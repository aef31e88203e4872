//! How many instances one batch of `sweep run` holds, and where that number came from: `--batch`,
//! the grid's `[sweep] batch`, or — when neither gives one — the backend: the device's adapter
//! ([`device_batch`]) or the CPU's default ([`CPU_BATCH`]).
//!
//! A batch is what one call of the integrator gets: on the device one sequence of dispatches, all
//! its instances stepping in lockstep, its results back when the last one finishes. Durability does
//! not follow the batch: its results are appended to the journal in groups of at most
//! [`JOURNAL_GROUP`] records, each group written and `fsync`ed as one, as soon as the batch returns
//! (a kill loses at most the batch in flight). The CPU backend keeps small batches, so its durable
//! groups stay small too.

use serde::Serialize;

use crate::grid::SweepPlan;
use crate::integrate::gpu::{binding_bytes_per_instance, binding_limit_bytes, GpuContext};

/// Instances per batch on the CPU reference without `--batch` or `[sweep] batch` (the default of
/// every backend before the device batch was sized): rayon spreads a batch over the threads, and a
/// kill loses at most one batch, a fraction of a second to seconds of work.
pub const CPU_BATCH: usize = 256;

/// Instances a hardware GPU's batch aims at: 2¹⁸ = 262,144. A data-centre GPU keeps of the order of
/// 10⁵ invocations resident (an H100: 132 SMs × 2048 = 270,336), fewer when registers limit
/// occupancy; a batch below that leaves most of the chip idle (256 instances fill < 0.1 % of an
/// H100), a batch above it runs in waves within each dispatch, which costs nothing but memory and
/// the work a kill loses. wgpu does not report the number of compute units, so this is a constant,
/// capped by the adapter's limits in [`device_batch`].
pub const HARDWARE_IN_FLIGHT: usize = 1 << 18;

/// f32 lanes of one SIMD register on a software adapter (lavapipe on AVX2: 8).
pub const SOFTWARE_LANES: usize = 8;

/// Workgroups per CPU thread a software adapter's batch gets, so that the uneven tail of a dispatch
/// (threads that finished their last workgroup while others still run theirs) is at most an eighth
/// of it.
pub const SOFTWARE_WORKGROUPS_PER_THREAD: usize = 8;

/// The smallest batch a software adapter gets: 1024 instances, four times the old default of 256
/// (on lavapipe, 2013 instances took 8.3–8.5 s in batches of 256 and 8.2–8.6 s in one batch:
/// the batch size does not move its rate), and small enough that a kill loses a few seconds of work.
pub const SOFTWARE_FLOOR: usize = 1024;

/// Most journal records appended and synced as one write: bounds the buffer a large device batch
/// needs (a record is ≈ 1–2 kB per window) and keeps the journal's durability per group of finished
/// results.
pub const JOURNAL_GROUP: usize = 4096;

/// What a device adapter allows (`wgpu::Limits` and its type), as [`device_batch`] needs them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeviceLimits {
    /// A software adapter (lavapipe): its width is the CPU's.
    pub software: bool,
    /// The most bytes one storage binding holds: the smaller of `max_storage_buffer_binding_size`
    /// and `max_buffer_size`.
    pub binding_bytes: u64,
    /// `max_compute_workgroups_per_dimension`.
    pub max_workgroups: u32,
    /// Invocations per workgroup (`layout::WORKGROUP_SIZE`).
    pub workgroup_size: u32,
    /// CPU threads a software adapter runs on.
    pub cpu_threads: usize,
}

impl DeviceLimits {
    /// The limits of the adapter `ctx` opened; a software adapter's CPU threads are this
    /// machine's (lavapipe runs one thread per core).
    pub fn of(ctx: &GpuContext) -> Self {
        Self {
            software: ctx.is_software(),
            binding_bytes: binding_limit_bytes(&ctx.limits),
            max_workgroups: ctx.limits.max_compute_workgroups_per_dimension,
            workgroup_size: crate::integrate::gpu::layout::WORKGROUP_SIZE,
            cpu_threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
        }
    }
}

/// Where a batch size came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BatchSource {
    /// `--batch`.
    Flag,
    /// `[sweep] batch`.
    Grid,
    /// The device adapter's limits ([`device_batch`]).
    Adapter,
    /// The CPU backend's default ([`CPU_BATCH`]).
    Cpu,
}

/// A batch size, where it came from, and how the rule reached it (for the run's first line and
/// `sweep plan`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BatchChoice {
    pub size: usize,
    pub source: BatchSource,
    pub rule: String,
}

impl std::fmt::Display for BatchChoice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.source {
            BatchSource::Flag => write!(f, "--batch"),
            BatchSource::Grid => write!(f, "the grid's [sweep] batch"),
            BatchSource::Adapter | BatchSource::Cpu => f.write_str(&self.rule),
        }
    }
}

/// The device batch: the instances that fill the adapter, within what it can bind.
///
/// * fill: a hardware GPU [`HARDWARE_IN_FLIGHT`]; a software adapter its CPU threads ×
///   [`SOFTWARE_WORKGROUPS_PER_THREAD`] workgroups of `workgroup_size` invocations (each thread
///   runs a workgroup [`SOFTWARE_LANES`] invocations at a time), at least [`SOFTWARE_FLOOR`];
/// * capped by the binding: `binding_bytes / bytes_per_instance` (the larger of an instance's
///   parameter and state blocks, as `gpu::run` splits), and by one dispatch's workgroups,
///   `max_workgroups × workgroup_size`.
pub fn device_batch(l: &DeviceLimits, bytes_per_instance: u64) -> BatchChoice {
    let (fill, why) = if l.software {
        let n = (l.cpu_threads * SOFTWARE_WORKGROUPS_PER_THREAD * l.workgroup_size as usize)
            .max(SOFTWARE_FLOOR);
        (
            n,
            format!(
                "software adapter: {} CPU threads × {SOFTWARE_WORKGROUPS_PER_THREAD} workgroups of {}, at least {SOFTWARE_FLOOR}",
                l.cpu_threads, l.workgroup_size
            ),
        )
    } else {
        (
            HARDWARE_IN_FLIGHT,
            format!("hardware GPU: {HARDWARE_IN_FLIGHT} in flight"),
        )
    };
    let by_binding = (l.binding_bytes / bytes_per_instance.max(1)) as usize;
    let by_dispatch = l.max_workgroups as usize * l.workgroup_size as usize;
    let size = fill.min(by_binding).min(by_dispatch).max(1);
    let cap = if size == by_binding && size < fill {
        format!(
            ", capped by the {} bytes of a binding at {bytes_per_instance} bytes per instance",
            l.binding_bytes
        )
    } else if size == by_dispatch && size < fill {
        format!(", capped by {} workgroups per dispatch", l.max_workgroups)
    } else {
        String::new()
    };
    BatchChoice {
        size,
        source: BatchSource::Adapter,
        rule: format!("adapter ({why}{cap})"),
    }
}

/// The batch of a run: `--batch`, else `[sweep] batch`, else the device's (`device`: its limits
/// and an instance's bytes, when the run is on the device), else [`CPU_BATCH`].
pub fn choose(
    flag: Option<usize>,
    grid: Option<usize>,
    device: Option<(DeviceLimits, u64)>,
) -> BatchChoice {
    let given = |size: usize, source| BatchChoice {
        size: size.max(1),
        source,
        rule: String::new(),
    };
    match (flag, grid, device) {
        (Some(n), _, _) => given(n, BatchSource::Flag),
        (None, Some(n), _) => given(n, BatchSource::Grid),
        (None, None, Some((l, bytes))) => device_batch(&l, bytes),
        (None, None, None) => BatchChoice {
            size: CPU_BATCH,
            source: BatchSource::Cpu,
            rule: format!("CPU default {CPU_BATCH}"),
        },
    }
}

/// The batch of a run of `plan`: `flag` (`--batch`), else `[sweep] batch`, else, when the run is
/// on the device (`on_device`, its context opened by `integrate`), the adapter's, else the CPU's.
pub fn for_plan(plan: &SweepPlan, flag: Option<usize>, on_device: bool) -> BatchChoice {
    let device = if flag.is_none() && plan.batch_size.is_none() && on_device {
        crate::integrate::with_gpu_context(DeviceLimits::of).map(|l| (l, instance_bytes(plan)))
    } else {
        None
    };
    choose(flag, plan.batch_size, device)
}

/// The binding bytes of one instance of `plan` (`gpu::binding_bytes_per_instance`): the first of
/// a few sampled instances that prepares, else the default parameters in the plan's scenario.
fn instance_bytes(plan: &SweepPlan) -> u64 {
    use crate::integrate::gpu::layout::DeviceLayout;
    super::sample_indices(plan, 8)
        .into_iter()
        .find_map(|k| super::step::prepare(plan, k).ok())
        .or_else(|| crate::scenario::Instance::prepare(&Default::default(), &plan.scenario).ok())
        .map_or(1, |i| binding_bytes_per_instance(&DeviceLayout::of(&i)))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Limits as wgpu reports them: an H100 (Vulkan: 4 GiB bindings, 65,535 workgroups per
    /// dimension) and lavapipe on a 2-core machine (2 GiB bindings, the same workgroup count).
    fn h100() -> DeviceLimits {
        DeviceLimits {
            software: false,
            binding_bytes: 4 << 30,
            max_workgroups: 65_535,
            workgroup_size: 32,
            cpu_threads: 16,
        }
    }

    fn lavapipe(threads: usize) -> DeviceLimits {
        DeviceLimits {
            software: true,
            binding_bytes: 2 << 30,
            max_workgroups: 65_535,
            workgroup_size: 32,
            cpu_threads: threads,
        }
    }

    /// The default device batch fills the adapter within its limits: a hardware GPU 2¹⁸, a small
    /// binding or dispatch limit caps it (and says so), lavapipe gets its threads' width with the
    /// floor; an explicit `--batch` or `[sweep] batch` wins, and the CPU keeps 256.
    #[test]
    fn the_default_device_batch_comes_from_the_adapters_limits() {
        let b = choose(None, None, Some((h100(), 1308)));
        assert_eq!(
            (b.size, b.source),
            (HARDWARE_IN_FLIGHT, BatchSource::Adapter)
        );
        assert!(b.to_string().starts_with("adapter (hardware GPU"), "{b}");
        // A ramp of 70 windows: 19.5 kB per instance; a 128 MiB binding holds 6883 of them.
        let small = DeviceLimits {
            binding_bytes: 128 << 20,
            ..h100()
        };
        let b = device_batch(&small, 19_500);
        assert_eq!(b.size, (128 << 20) / 19_500);
        assert!(
            b.rule.contains("capped by the 134217728 bytes"),
            "{}",
            b.rule
        );
        let few_groups = DeviceLimits {
            max_workgroups: 1000,
            ..h100()
        };
        let b = device_batch(&few_groups, 1308);
        assert_eq!(b.size, 32_000);
        assert!(b.rule.contains("capped by 1000 workgroups"), "{}", b.rule);
        // Lavapipe: 2 threads × 8 × 32 = 512, below the floor; 64 threads: 16,384.
        assert_eq!(device_batch(&lavapipe(2), 1308).size, SOFTWARE_FLOOR);
        assert_eq!(device_batch(&lavapipe(64), 1308).size, 64 * 8 * 32);
        assert!(device_batch(&lavapipe(2), 1308)
            .rule
            .contains("2 CPU threads × 8 workgroups of 32"));
        // Explicit sizes win, in that order; the CPU default.
        let b = choose(Some(7), Some(9), Some((h100(), 1308)));
        assert_eq!(
            (b.size, b.source, b.to_string()),
            (7, BatchSource::Flag, "--batch".into())
        );
        let b = choose(None, Some(9), Some((h100(), 1308)));
        assert_eq!((b.size, b.source), (9, BatchSource::Grid));
        let b = choose(None, None, None);
        assert_eq!((b.size, b.source), (CPU_BATCH, BatchSource::Cpu));
    }
}
