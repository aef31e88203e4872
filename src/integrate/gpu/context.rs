//! The GPU context: instance, adapter, device, queue and the compiled pipelines, created once and
//! reused across batches.

use std::collections::HashMap;
use std::time::Duration;

use crate::integrate::gpu::layout::DeviceLayout;
use crate::integrate::IntegrateError;

/// Which adapters [`GpuContext::new`] accepts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AdapterChoice {
    /// A hardware adapter if there is one, else a software one (lavapipe/llvmpipe).
    PreferHardware,
    /// Only a software adapter (for tests that must behave the same everywhere).
    SoftwareOnly,
}

pub struct GpuContext {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    pub limits: wgpu::Limits,
    /// Device memory one batch may allocate, bytes (`None`: whatever the device grants). A batch
    /// above it fails like an allocation failure and is split and retried, so the path a real
    /// out-of-memory error takes is exercised, and a shared GPU can be capped.
    pub memory_budget_bytes: Option<u64>,
    /// Shader variant of the pipelines (the tuned one unless a benchmark ablates it).
    pub variant: super::layout::ShaderVariant,
    /// Iterations per chunk instead of the length sized from the shortest revolution
    /// (`gpu::chunk_iterations`). Results do not depend on it; a chunk longer than a revolution
    /// exercises the path where a second revolution waits for the chunk's end.
    pub chunk_override: Option<u32>,
    /// Loop iterations per dispatch instead of 8192 (still capped for Mesa's loop limit). Results do
    /// not depend on it; a few iterations per dispatch put steps, mode re-evaluations and waiting
    /// revolutions across dispatch boundaries.
    pub iterations_override: Option<u32>,
    /// Keyed by the whole device layout (connections, windows, parameter offsets, table slots) and
    /// the variant: two layouts that differ only in their slip-table slots are two pipelines.
    pipelines: HashMap<
        (DeviceLayout, super::layout::ShaderVariant),
        (wgpu::ComputePipeline, wgpu::BindGroupLayout),
    >,
}

impl GpuContext {
    /// Opens the best adapter wgpu reaches (Vulkan, Metal, DX12, GL).
    pub fn new(choice: AdapterChoice) -> Result<Self, IntegrateError> {
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapters = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
        if adapters.is_empty() {
            return Err(IntegrateError::NoAdapter(
                "wgpu found no adapter (on Linux install mesa-vulkan-drivers for the software adapter)".into(),
            ));
        }
        let is_software = |a: &wgpu::Adapter| a.get_info().device_type == wgpu::DeviceType::Cpu;
        let rank = |a: &wgpu::Adapter| {
            let i = a.get_info();
            let kind = match i.device_type {
                wgpu::DeviceType::DiscreteGpu => 0,
                wgpu::DeviceType::IntegratedGpu => 1,
                wgpu::DeviceType::VirtualGpu => 2,
                wgpu::DeviceType::Other => 3,
                wgpu::DeviceType::Cpu => 4,
            };
            // Prefer Vulkan/Metal/DX12 over GL (GL blocks in submit and times out its fences).
            let api = if i.backend == wgpu::Backend::Gl { 1 } else { 0 };
            (kind, api)
        };
        let mut candidates: Vec<wgpu::Adapter> = adapters
            .into_iter()
            .filter(|a| choice == AdapterChoice::PreferHardware || is_software(a))
            .collect();
        candidates.sort_by_key(rank);
        let adapter = candidates.into_iter().next().ok_or_else(|| {
            IntegrateError::NoAdapter(
                "no software adapter (install mesa-vulkan-drivers for lavapipe)".into(),
            )
        })?;
        let info = adapter.get_info();
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("sweep"),
            required_features: wgpu::Features::empty(),
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| IntegrateError::Device(format!("request_device on {}: {e}", info.name)))?;
        Ok(Self {
            device,
            queue,
            info,
            limits,
            memory_budget_bytes: None,
            variant: Default::default(),
            chunk_override: None,
            iterations_override: None,
            pipelines: HashMap::new(),
        })
    }

    /// "name (driver driver_info, backend)".
    pub fn describe(&self) -> String {
        format!(
            "{} ({} {}, {:?}, {:?})",
            self.info.name,
            self.info.driver,
            self.info.driver_info,
            self.info.backend,
            self.info.device_type
        )
    }

    pub fn is_software(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
    }

    /// The layout of a pipeline compiled earlier (for the current variant) that holds a batch of
    /// `layout`'s instances ([`DeviceLayout::holds`]: more windows or table slots), the
    /// smallest such, if it needs at most twice `layout`'s device bytes per instance. A new pipeline
    /// costs a compilation at its first dispatch (seconds on a software adapter); a wider one only
    /// memory, and results do not depend on the padding.
    pub fn compiled_layout_holding(&self, layout: &DeviceLayout) -> Option<DeviceLayout> {
        let own = super::binding_bytes_per_instance(layout);
        self.pipelines
            .keys()
            .filter(|(l, v)| *v == self.variant && l.holds(layout))
            .map(|(l, _)| l)
            .filter(|l| super::binding_bytes_per_instance(l) <= 2 * own)
            .min_by_key(|l| super::binding_bytes_per_instance(l))
            .cloned()
    }

    /// The pipeline for a device layout, compiled on first use.
    pub fn pipeline(
        &mut self,
        layout: &DeviceLayout,
    ) -> Result<&(wgpu::ComputePipeline, wgpu::BindGroupLayout), IntegrateError> {
        let key = (layout.clone(), self.variant);
        if !self.pipelines.contains_key(&key) {
            let src = super::shader::module_source(layout, self.variant);
            let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
            let module = self
                .device
                .create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some("driveline"),
                    source: wgpu::ShaderSource::Wgsl(src.into()),
                });
            let storage = |binding: u32, read_only: bool| wgpu::BindGroupLayoutEntry {
                binding,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Storage { read_only },
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            };
            let bgl = self
                .device
                .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                    label: Some("driveline"),
                    entries: &[
                        storage(0, true),
                        storage(1, false),
                        storage(2, false),
                        storage(3, false),
                        wgpu::BindGroupLayoutEntry {
                            binding: 4,
                            visibility: wgpu::ShaderStages::COMPUTE,
                            ty: wgpu::BindingType::Buffer {
                                ty: wgpu::BufferBindingType::Uniform,
                                has_dynamic_offset: false,
                                min_binding_size: wgpu::BufferSize::new(std::mem::size_of::<
                                    super::GpuJob,
                                >(
                                )
                                    as u64),
                            },
                            count: None,
                        },
                    ],
                });
            let pl = self
                .device
                .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                    label: Some("driveline"),
                    bind_group_layouts: &[Some(&bgl)],
                    immediate_size: 0,
                });
            let pipeline = self
                .device
                .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some("integrate"),
                    layout: Some(&pl),
                    module: &module,
                    entry_point: Some("integrate"),
                    compilation_options: Default::default(),
                    cache: None,
                });
            if let Some(e) = pollster::block_on(scope.pop()) {
                return Err(IntegrateError::Device(format!(
                    "shader/pipeline creation failed: {e}"
                )));
            }
            self.pipelines.insert(key.clone(), (pipeline, bgl));
        }
        Ok(&self.pipelines[&key])
    }

    /// Waits for the queue, polling in a loop (the GL backend's fence waits time out after ~2 s).
    pub fn wait(&self) -> Result<(), IntegrateError> {
        loop {
            match self.device.poll(wgpu::PollType::Wait {
                submission_index: None,
                timeout: Some(Duration::from_secs(5)),
            }) {
                Ok(_) => return Ok(()),
                Err(wgpu::PollError::Timeout) => continue,
                Err(e) => return Err(IntegrateError::Device(format!("device poll: {e}"))),
            }
        }
    }
}
