//! Probes: one device function of the model evaluated on a buffer of inputs, so that a test can
//! compare it input by input with the Rust function evaluated in f32 (`tests/probes.rs`).
//!
//! A probe shader is the device module itself (`shader::module_source`, the same WGSL files and
//! generated functions the `integrate` pipeline compiles) with a `probe` entry point appended. For
//! case i the entry point reads `PROBE_IN` floats of `probe_in` into `x` — `x[0]` is the index of the
//! parameter block the case runs with, `x[1..]` the function's arguments — loads that block
//! (`load_params`), runs the probe's body (WGSL statements that write `r[0..PROBE_OUT]`) and stores `r`
//! to `probe_out`. Several parameter sets (e.g. the four control laws) run in one dispatch.

use wgpu::util::DeviceExt;

use crate::integrate::gpu::{read_buffer, GpuContext};
use crate::integrate::IntegrateError;

/// Invocations per workgroup of the probe entry point.
const PROBE_WORKGROUP: u32 = 64;

/// A probe shader: module source with a `probe` entry point, and its per-case strides.
#[derive(Clone, Debug)]
pub struct ProbeShader {
    /// The whole WGSL source (the device module, then the probe entry point). Tests may edit it
    /// (plant a mutation) before [`ProbeShader::run`].
    pub source: String,
    /// Floats per case in the input buffer: the parameter-block index, then the arguments.
    pub inputs_per_case: usize,
    /// Floats per case in the output buffer.
    pub outputs_per_case: usize,
}

impl ProbeShader {
    /// The device module `module` (see `shader::module_source`) with a probe entry point whose body
    /// maps the arguments `x[1..=arguments]` to the outputs `r[0..outputs]`, e.g.
    /// `r[0] = damper_torque(x[1], x[2]);`.
    pub fn new(module: &str, arguments: usize, outputs: usize, body: &str) -> Self {
        let inputs_per_case = arguments + 1;
        let source = format!(
            "{module}
// --- probe entry point (src/integrate/gpu/probe.rs) ---
const PROBE_IN: u32 = {inputs_per_case}u;
const PROBE_OUT: u32 = {outputs}u;
@group(1) @binding(0) var<storage, read> probe_in: array<f32>;
@group(1) @binding(1) var<storage, read_write> probe_out: array<f32>;
@compute @workgroup_size({PROBE_WORKGROUP})
fn probe(@builtin(global_invocation_id) gid: vec3<u32>) {{
    let ci = gid.x;
    if (ci >= arrayLength(&probe_out) / PROBE_OUT) {{
        return;
    }}
    var x: array<f32, PROBE_IN>;
    for (var k = 0u; k < PROBE_IN; k++) {{
        x[k] = probe_in[ci * PROBE_IN + k];
    }}
    load_params(u32(x[0]) * P_STRIDE);
    var r: array<f32, PROBE_OUT>;
    {body}
    for (var k = 0u; k < PROBE_OUT; k++) {{
        probe_out[ci * PROBE_OUT + k] = r[k];
    }}
}}
"
        );
        Self {
            source,
            inputs_per_case,
            outputs_per_case: outputs,
        }
    }

    /// Runs the probe on `ctx`: `param_blocks` holds the parameter blocks (each `P_STRIDE` floats,
    /// `layout::pack_params`), `inputs` the cases (`inputs_per_case` floats each). Returns the
    /// outputs, `outputs_per_case` floats per case. A source that does not compile is an error.
    pub fn run(
        &self,
        ctx: &GpuContext,
        param_blocks: &[f32],
        inputs: &[f32],
    ) -> Result<Vec<f32>, IntegrateError> {
        assert_eq!(inputs.len() % self.inputs_per_case, 0, "whole cases");
        let cases = inputs.len() / self.inputs_per_case;
        let device = &ctx.device;
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("probe"),
            source: wgpu::ShaderSource::Wgsl(self.source.as_str().into()),
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("probe"),
            layout: None,
            module: &module,
            entry_point: Some("probe"),
            compilation_options: Default::default(),
            cache: None,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(IntegrateError::Device(format!("probe shader: {e}")));
        }
        let storage = |label, contents: &[f32], usage| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: bytemuck::cast_slice(contents),
                usage,
            })
        };
        let out_bytes = (cases * self.outputs_per_case * 4) as u64;
        let params_buf = storage("probe params", param_blocks, wgpu::BufferUsages::STORAGE);
        let in_buf = storage("probe in", inputs, wgpu::BufferUsages::STORAGE);
        let out_buf = storage(
            "probe out",
            &vec![f32::NAN; cases * self.outputs_per_case],
            wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        );
        let read = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("probe readback"),
            size: out_bytes,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let group = |index: u32, buffers: &[&wgpu::Buffer]| {
            let entries: Vec<wgpu::BindGroupEntry> = buffers
                .iter()
                .enumerate()
                .map(|(binding, b)| wgpu::BindGroupEntry {
                    binding: binding as u32,
                    resource: b.as_entire_binding(),
                })
                .collect();
            device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("probe"),
                layout: &pipeline.get_bind_group_layout(index),
                entries: &entries,
            })
        };
        let params_group = group(0, &[&params_buf]);
        let probe_group = group(1, &[&in_buf, &out_buf]);
        let mut enc = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("probe"),
        });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("probe"),
                timestamp_writes: None,
            });
            pass.set_pipeline(&pipeline);
            pass.set_bind_group(0, &params_group, &[]);
            pass.set_bind_group(1, &probe_group, &[]);
            pass.dispatch_workgroups((cases as u32).div_ceil(PROBE_WORKGROUP), 1, 1);
        }
        enc.copy_buffer_to_buffer(&out_buf, 0, &read, 0, out_bytes);
        ctx.queue.submit([enc.finish()]);
        let bytes = read_buffer(ctx, &read)?;
        Ok(bytemuck::cast_slice(&bytes).to_vec())
    }
}
