//! The device path: the driveline in WGSL (`shaders/*.wgsl`, assembled by `shader.rs`), one invocation per instance,
//! all instances of a batch stepping in lockstep with the same dt.
//!
//! State stays on the device between dispatches; each dispatch runs a bounded number of loop
//! iterations (few enough for driver watchdogs and for Mesa's 65,535-loop-iteration limit on
//! software adapters), and
//! after each one the host reads two counters back: how many running invocations went through fewer
//! loop iterations than asked (must be 0: a silently truncated shader loop fails loudly) and how many
//! are still running. Instances advance at their own pace (a mode switch costs an iteration that
//! takes no step, and a second revolution ending within one chunk idles its invocation until the
//! chunk's end), so the host dispatches until none is running.
//! Only the accumulators come back at the end: memory is O(instances × windows), never O(steps).
//!
//! On a software adapter (lavapipe) a pipeline is compiled to machine code by LLVM at its first
//! dispatch, ≈ 10–15 s on an idle 2-core VM for this shader (minutes under load), and Mesa keeps
//! the result in its on-disk shader cache (`~/.cache/mesa_shader_cache`, `MESA_SHADER_CACHE_DIR`),
//! so a layout's first run on a machine is slow and later ones are not
//! (results/2026-12-24-fewlong/). Few long instances take well under a second to integrate there:
//! their cost is the number of distinct layouts, which `run` keeps small. With `SWEEP_GPU_TRACE`
//! set, every batch prints one `gpu-trace:` line on stderr (instances, chunk, iterations,
//! dispatches, pipeline creation and first-dispatch times, running instances per dispatch).

pub mod codegen;
pub mod context;
pub mod contract;
pub mod layout;
pub mod probe;
pub mod shader;

use wgpu::util::DeviceExt;

use crate::integrate::IntegrateError;
use crate::metrics::{InstanceResult, InstanceStatus};
use crate::scenario::Instance;
pub use context::{AdapterChoice, GpuContext};
pub use contract::{DeviceStatus, GpuJob};
use layout::{pack_params, DeviceLayout, CONTROL_STRIDE, WORKGROUP_SIZE};

/// Per-stage wall times of a GPU run, s.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct GpuTimings {
    pub upload_s: f64,
    pub dispatch_s: f64,
    pub readback_s: f64,
    /// Host reduction of the read-back accumulators to metrics (WindowSums::finish), s.
    pub reduce_s: f64,
    pub dispatches: u64,
    pub batches: u64,
}

/// Loop iterations per dispatch (`GpuJob::iterations`): at most 8192, and on software adapters few
/// enough that the shader's loops stay below Mesa's limit of 65,535 iterations (with a margin).
/// An iteration advances one step, or re-evaluates a step start whose modes switched, or idles
/// while a revolution waits for its window (see `shaders/step.wgsl`).
pub fn iterations_per_dispatch(ctx: &GpuContext, layout: &DeviceLayout, chunk: u32) -> u32 {
    let mut iterations = ctx.iterations_override.map_or(8192, |i| i.max(1) as usize);
    if ctx.is_software() {
        while iterations > 1 && layout.loop_iterations(iterations, chunk as usize) > 60_000 {
            iterations /= 2;
        }
    }
    iterations as u32
}

/// Iterations per chunk: at most the steps of the shortest revolution, so that at most one
/// revolution ends per chunk (a second one would idle its invocation until the chunk's end), and at
/// most `layout::CHUNK`. `revs_per_step` bounds the revolutions per step. Results do not depend on
/// the chunk length (`GpuContext::chunk_override`), only the idle time does.
pub fn chunk_iterations(revs_per_step: f64) -> u32 {
    let shortest_revolution = (1.0 / revs_per_step.max(1e-9)).floor();
    (shortest_revolution as u32).clamp(1, layout::CHUNK as u32)
}

/// Loop iterations an instance of at most `max_steps` steps can need: a step is at most
/// `1 + MAX_EVENTS_PER_STEP` sub-steps, each with at most three re-evaluations at its start (an
/// engagement and two switches), plus one iteration per located event, and a revolution idles its
/// invocation for less than a chunk (of `chunk` iterations) at most once. `revs_per_step` bounds
/// the revolutions per step.
pub fn max_iterations(max_steps: u64, revs_per_step: f64, chunk: u32) -> u64 {
    let revolutions = (max_steps as f64 * revs_per_step).ceil() as u64 + 1;
    let events = crate::integrate::events::MAX_EVENTS_PER_STEP as u64;
    let per_step = 4 * (1 + events) + events;
    per_step * max_steps + revolutions * chunk as u64
}

/// Bytes of one instance in a storage binding: the larger of its parameter and state blocks.
pub fn binding_bytes_per_instance(layout: &DeviceLayout) -> u64 {
    layout.state_stride().max(layout.param_stride) as u64 * 4
}

/// The largest binding `limits` allow: the smaller of `max_storage_buffer_binding_size` and
/// `max_buffer_size`, bytes.
pub fn binding_limit_bytes(limits: &wgpu::Limits) -> u64 {
    limits
        .max_storage_buffer_binding_size
        .min(limits.max_buffer_size)
}

/// The most instances of `layout` one batch can hold within `limits`: its buffers' bindings and one
/// dispatch's workgroups.
pub fn max_batch_instances(limits: &wgpu::Limits, layout: &DeviceLayout) -> usize {
    let by_binding = binding_limit_bytes(limits) / binding_bytes_per_instance(layout);
    let by_groups = limits.max_compute_workgroups_per_dimension as u64 * WORKGROUP_SIZE as u64;
    (by_binding.min(by_groups) as usize).max(1)
}

/// Integrates `instances` on the device, splitting into batches that fit the adapter's limits.
pub fn run(
    ctx: &mut GpuContext,
    instances: &[Instance],
    dt_s: f64,
) -> Result<(Vec<InstanceResult>, GpuTimings), IntegrateError> {
    let mut results: Vec<Option<InstanceResult>> = vec![None; instances.len()];
    let mut timings = GpuTimings::default();
    // Group by device layout (chain length, constant or table setpoint): one pipeline each.
    // Table-driven instances share the slots of the group's longest table (shorter tables padded,
    // `layout::table_fields`) and every instance the group's largest window count
    // (`DeviceLayout::batches_with`); constant-setpoint instances never join table-driven ones.
    // A group runs in a pipeline compiled earlier if one holds it (`GpuContext::compiled_layout_holding`):
    // on a software adapter each new pipeline costs seconds of compilation, more than a few long
    // instances take to integrate.
    let mut groups: Vec<(DeviceLayout, Vec<usize>)> = Vec::new();
    for (k, inst) in instances.iter().enumerate() {
        let l = DeviceLayout::of(inst);
        match groups.iter_mut().find(|g| g.0.batches_with(&l)) {
            Some(g) => {
                g.0 = g.0.clone().widened_to(&l);
                g.1.push(k)
            }
            None => groups.push((l, vec![k])),
        }
    }
    for (layout, members) in groups {
        let layout = ctx.compiled_layout_holding(&layout).unwrap_or(layout);
        let mut batch = max_batch_instances(&ctx.limits, &layout);
        let mut start = 0;
        while start < members.len() {
            let end = (start + batch).min(members.len());
            let idx = &members[start..end];
            let batch_instances: Vec<Instance> =
                idx.iter().map(|&k| instances[k].clone()).collect();
            match run_batch(ctx, &layout, &batch_instances, dt_s, &mut timings) {
                Ok(rs) => {
                    for (&k, r) in idx.iter().zip(rs) {
                        results[k] = Some(r);
                    }
                    start = end;
                }
                Err(BatchError::OutOfMemory(msg)) if batch > 1 => {
                    batch = (end - start).div_ceil(2);
                    eprintln!(
                        "gpu: a batch of {} instances did not fit ({msg}); retrying with {batch}",
                        end - start
                    );
                }
                Err(BatchError::OutOfMemory(msg)) => return Err(IntegrateError::Device(msg)),
                Err(BatchError::Fatal(e)) => return Err(e),
            }
        }
    }
    Ok((
        results
            .into_iter()
            .map(|r| r.expect("every instance ran"))
            .collect(),
        timings,
    ))
}

enum BatchError {
    OutOfMemory(String),
    Fatal(IntegrateError),
}

impl From<IntegrateError> for BatchError {
    fn from(e: IntegrateError) -> Self {
        BatchError::Fatal(e)
    }
}

pub(crate) fn read_buffer(ctx: &GpuContext, buf: &wgpu::Buffer) -> Result<Vec<u8>, IntegrateError> {
    let slice = buf.slice(..);
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    ctx.wait()?;
    rx.recv()
        .map_err(|_| IntegrateError::Device("map callback never ran".into()))?
        .map_err(|e| IntegrateError::Device(format!("map_async: {e}")))?;
    let bytes = slice
        .get_mapped_range()
        .map_err(|e| IntegrateError::Device(format!("mapped range: {e:?}")))?
        .to_vec();
    buf.unmap();
    Ok(bytes)
}

fn run_batch(
    ctx: &mut GpuContext,
    layout: &DeviceLayout,
    instances: &[Instance],
    dt_s: f64,
    timings: &mut GpuTimings,
) -> Result<Vec<InstanceResult>, BatchError> {
    let t0 = std::time::Instant::now();
    let n = instances.len();
    let max_speed = instances
        .iter()
        .map(|i| i.max_speed_rpm)
        .fold(0.0, f64::max);
    // Engine speed ripples ±5 % around the mean: bound the revolutions per step with 1.5× the top speed.
    let revs_per_step = 1.5 * max_speed / 60.0 * dt_s;
    let chunk = ctx
        .chunk_override
        .unwrap_or_else(|| chunk_iterations(revs_per_step))
        .max(1);
    let iterations = iterations_per_dispatch(ctx, layout, chunk);
    let tp = std::time::Instant::now();
    let (pipeline, bgl) = ctx.pipeline(layout)?.clone();
    let pipeline_s = tp.elapsed().as_secs_f64();
    let device = &ctx.device;

    // Device bytes of the batch: parameters, state and control (each with its readback twin but
    // the parameters), check counters (8 bytes) and the job uniform.
    let bytes = 4
        * n as u64
        * (layout.param_stride + 2 * layout.state_stride() + 2 * CONTROL_STRIDE) as u64
        + 8
        + std::mem::size_of::<GpuJob>() as u64;
    if let Some(budget) = ctx.memory_budget_bytes {
        if bytes > budget {
            return Err(BatchError::OutOfMemory(format!(
                "{n} instances need {bytes} bytes of device memory, above the budget of {budget}"
            )));
        }
    }
    let scope = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
    let params = pack_params(layout, instances, dt_s);
    let mut state = Vec::with_capacity(n * layout.state_stride());
    for inst in instances {
        state.extend(layout.initial_state(inst));
    }
    let control = vec![0u32; n * CONTROL_STRIDE];
    let usage_rw =
        wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST;
    let params_buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("params"),
        contents: bytemuck::cast_slice(&params),
        usage: wgpu::BufferUsages::STORAGE,
    });
    let state_buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("state"),
        contents: bytemuck::cast_slice(&state),
        usage: usage_rw,
    });
    let control_buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("control"),
        contents: bytemuck::cast_slice(&control),
        usage: usage_rw,
    });
    let check_buf = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("check"),
        size: 8,
        usage: usage_rw,
        mapped_at_creation: false,
    });
    let job = GpuJob {
        n_instances: n as u32,
        iterations,
        dt: dt_s as f32,
        one: 1.0,
        chunk,
        pad0: 0,
        pad1: 0,
        pad2: 0,
    };
    let job_buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("job"),
        contents: bytemuck::bytes_of(&job),
        usage: wgpu::BufferUsages::UNIFORM,
    });
    let readback = |size: u64, label| {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    };
    let check_read = readback(8, "check readback");
    let state_read = readback((state.len() * 4) as u64, "state readback");
    let control_read = readback((control.len() * 4) as u64, "control readback");
    if let Some(e) = pollster::block_on(scope.pop()) {
        return Err(BatchError::OutOfMemory(e.to_string()));
    }
    let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("driveline"),
        layout: &bgl,
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: params_buf.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: state_buf.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 2,
                resource: control_buf.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 3,
                resource: check_buf.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 4,
                resource: job_buf.as_entire_binding(),
            },
        ],
    });
    timings.upload_s += t0.elapsed().as_secs_f64();
    timings.batches += 1;

    let t1 = std::time::Instant::now();
    let max_steps = instances
        .iter()
        .map(|i| i.schedule.max_steps(dt_s))
        .max()
        .unwrap_or(0);
    let max_dispatches =
        max_iterations(max_steps, revs_per_step, chunk).div_ceil(iterations as u64) + 2;
    let groups = (n as u32).div_ceil(WORKGROUP_SIZE);
    let mut reported = 0u64; // instances of this batch counted in INSTANCES_DONE
    let d0 = timings.dispatches;
    let mut first_s = 0.0;
    let mut running_trace: Vec<(u32, u32)> = Vec::new();
    for d in 0..max_dispatches {
        ctx.queue
            .write_buffer(&check_buf, 0, bytemuck::cast_slice(&[0u32, 0u32]));
        let mut enc = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("step"),
            });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("integrate"),
                timestamp_writes: None,
            });
            pass.set_pipeline(&pipeline);
            pass.set_bind_group(0, &bind, &[]);
            pass.dispatch_workgroups(groups, 1, 1);
        }
        enc.copy_buffer_to_buffer(&check_buf, 0, &check_read, 0, 8);
        ctx.queue.submit([enc.finish()]);
        let c = read_buffer(ctx, &check_read)?;
        let words: &[u32] = bytemuck::cast_slice(&c);
        timings.dispatches += 1;
        if d == 0 {
            first_s = t1.elapsed().as_secs_f64();
        }
        match running_trace.last_mut() {
            Some((r, c)) if *r == words[1] => *c += 1,
            _ => running_trace.push((words[1], 1)),
        }
        if words[0] > 0 {
            return Err(BatchError::Fatal(IntegrateError::Device(format!(
                "dispatch {d}: {} running invocations went through fewer than {iterations} loop iterations — the driver cut the shader's loops short",
                words[0]
            ))));
        }
        let done = (n as u64).saturating_sub(words[1] as u64);
        crate::integrate::INSTANCES_DONE.fetch_add(
            done.saturating_sub(reported),
            std::sync::atomic::Ordering::Relaxed,
        );
        reported = reported.max(done);
        if words[1] == 0 {
            break;
        }
    }
    timings.dispatch_s += t1.elapsed().as_secs_f64();
    if std::env::var_os("SWEEP_GPU_TRACE").is_some() {
        eprintln!(
            "gpu-trace: n {n} max_steps {max_steps} chunk {chunk} iterations {iterations} max_dispatches {max_dispatches} dispatches {} pipeline_s {pipeline_s:.3} first_dispatch_s {first_s:.3} dispatch_s {:.3} steps {:?} running×dispatches {:?}",
            timings.dispatches - d0,
            t1.elapsed().as_secs_f64(),
            instances.iter().map(|i| i.schedule.max_steps(dt_s)).collect::<Vec<_>>(),
            running_trace
        );
    }

    let t2 = std::time::Instant::now();
    let mut enc = ctx
        .device
        .create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("readback"),
        });
    enc.copy_buffer_to_buffer(&state_buf, 0, &state_read, 0, (state.len() * 4) as u64);
    enc.copy_buffer_to_buffer(
        &control_buf,
        0,
        &control_read,
        0,
        (control.len() * 4) as u64,
    );
    ctx.queue.submit([enc.finish()]);
    let state_bytes = read_buffer(ctx, &state_read)?;
    let control_bytes = read_buffer(ctx, &control_read)?;
    let state: &[f32] = bytemuck::cast_slice(&state_bytes);
    let control: &[u32] = bytemuck::cast_slice(&control_bytes);
    timings.readback_s += t2.elapsed().as_secs_f64();
    let t3 = std::time::Instant::now();
    let mut out = Vec::with_capacity(n);
    for (k, inst) in instances.iter().enumerate() {
        let c = &control[k * CONTROL_STRIDE..(k + 1) * CONTROL_STRIDE];
        let t = c[0] as f64 * dt_s;
        let status = match DeviceStatus::from_code(c[1]) {
            Some(DeviceStatus::Completed) => InstanceStatus::Completed,
            Some(DeviceStatus::NonFinite) => InstanceStatus::NonFinite { t_s: t },
            Some(DeviceStatus::StepLimit) => InstanceStatus::StepLimit { t_s: t },
            Some(DeviceStatus::Running) | None => {
                return Err(BatchError::Fatal(IntegrateError::Device(format!(
                    "instance {k} ended with status {}",
                    c[1]
                ))))
            }
        };
        let s = &state[k * layout.state_stride()..(k + 1) * layout.state_stride()];
        // The instance's own windows: a batch with more (`DeviceLayout::widened_to`) pads them.
        let windows = layout
            .window_sums(s)
            .iter()
            .zip(layout.window_setpoints(s, inst.plant.controller.slip_req_rpm))
            .take(inst.schedule.window_count())
            .map(|(w, setpoint)| w.finish(setpoint, inst.plant.alpha_ref, &inst.plant.orders))
            .collect();
        let adaptive = matches!(
            inst.schedule,
            crate::scenario::Schedule::Steady {
                adaptive: Some(_),
                ..
            }
        );
        out.push(InstanceResult {
            status,
            windows,
            // Steps begun (`InstanceResult::steps`): a run that ended inside a step, on a located
            // event, has a nonzero fraction of it done.
            steps: c[0] as u64 + u64::from(s[layout.s_step_fraction()] > 0.0),
            settle: layout.settling(s, adaptive, c[4]),
        });
    }
    timings.reduce_s += t3.elapsed().as_secs_f64();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A chunk is at most the shortest revolution long (so at most one revolution ends in it), at
    /// most `layout::CHUNK`, and at least one iteration.
    #[test]
    fn chunks_fit_inside_the_shortest_revolution() {
        for (rpm, dt) in [
            (1600.0, 1e-4),
            (900.0, 1e-4),
            (6000.0, 1e-4),
            (1250.0, 2e-6),
        ] {
            let revs_per_step = 1.5 * rpm / 60.0 * dt;
            let c = chunk_iterations(revs_per_step);
            assert!(
                c >= 1 && c as usize <= layout::CHUNK,
                "{rpm} rpm, dt {dt}: {c}"
            );
            assert!(c as f64 * revs_per_step <= 1.0, "{rpm} rpm, dt {dt}: {c}");
        }
        // 1600 rpm × 1.5 at 1e-4 s: a revolution takes at least 250 steps.
        assert_eq!(chunk_iterations(1.5 * 1600.0 / 60.0 * 1e-4), 250);
        assert_eq!(chunk_iterations(0.0), layout::CHUNK as u32);
    }
}
