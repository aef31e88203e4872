//! Integration backends. The model never learns which one runs it: [`integrate`] takes prepared
//! instances and a backend choice and returns one [`InstanceResult`] per instance, in order.

pub mod cpu;
pub mod events;
pub mod gpu;
pub mod settle;
pub mod step_size;
pub mod tableau;

use serde::{Deserialize, Serialize};

use crate::metrics::InstanceResult;
use crate::scenario::Instance;

/// The step: given, or chosen by [`step_size::choose_step`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StepSize {
    /// `step = "auto"`: the automatic rule; a grid it cannot be evaluated on is an error.
    Auto,
    Fixed(f64),
    /// No `step` given: the automatic rule, as `Auto` (docs/model.md §7; the accuracy table that
    /// justifies it is results/2026-12-18-step-accuracy/README.md), except that a grid the rule
    /// cannot be evaluated on (no feasible instance in the sample, a Jacobian it cannot
    /// linearise) runs at [`crate::grid::FALLBACK_STEP_S`] instead of failing, the reason recorded.
    Default,
}

/// Which backend integrates a batch (`--backend auto|gpu|cpu`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Backend {
    /// A hardware GPU if present, else a software adapter, else the CPU reference.
    #[default]
    Auto,
    /// A wgpu adapter; an error if there is none.
    Gpu,
    /// The f64 CPU reference (rayon).
    Cpu,
}

impl std::str::FromStr for Backend {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(Self::Auto),
            "gpu" => Ok(Self::Gpu),
            "cpu" => Ok(Self::Cpu),
            o => Err(format!("unknown backend `{o}` (expected auto, gpu or cpu)")),
        }
    }
}

/// What actually ran a batch, for the output and the results manifest.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BackendInfo {
    /// "cpu-f64" or "gpu-f32".
    pub kind: String,
    /// Adapter name, driver and graphics API (GPU), or the thread count (CPU).
    pub description: String,
}

#[derive(Debug, thiserror::Error)]
pub enum IntegrateError {
    #[error("no GPU adapter is available: {0}")]
    NoAdapter(String),
    #[error("GPU failure: {0}")]
    Device(String),
}

/// The process-wide GPU context: opened once (adapter, device, compiled pipelines) and reused by every
/// batch, since a software adapter takes seconds to compile the shader. `None` inside once opening
/// failed, with the reason.
static GPU_CONTEXT: std::sync::OnceLock<std::sync::Mutex<Result<gpu::GpuContext, String>>> =
    std::sync::OnceLock::new();

/// Instances finished by [`integrate`] in this process so far, on either backend: the CPU counts
/// each instance as it ends, the device after each dispatch (the instances no longer running).
/// For progress display only (`sweep run` reads its growth while a batch integrates).
pub static INSTANCES_DONE: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// Integrates all `instances` with step `dt_s` on the chosen backend. `Auto` takes a hardware adapter
/// if present, else a software one, else the CPU reference, and says which (and why) in
/// [`BackendInfo`].
/// `f` of the device context, once [`integrate`] has opened it (on `gpu` or `auto`); `None`
/// before, or when there is no adapter.
pub fn with_gpu_context<R>(f: impl FnOnce(&gpu::GpuContext) -> R) -> Option<R> {
    let guard = GPU_CONTEXT.get()?.lock().ok()?;
    guard.as_ref().ok().map(f)
}

pub fn integrate(
    instances: &[Instance],
    dt_s: f64,
    backend: Backend,
) -> Result<(Vec<InstanceResult>, BackendInfo), IntegrateError> {
    let cpu = |note: &str| {
        (
            cpu::run_all::<f64>(instances, dt_s),
            BackendInfo {
                kind: "cpu-f64".into(),
                description: format!("rayon, {} threads{note}", rayon::current_num_threads()),
            },
        )
    };
    if backend == Backend::Cpu {
        return Ok(cpu(""));
    }
    let cell = GPU_CONTEXT.get_or_init(|| {
        std::sync::Mutex::new(
            gpu::GpuContext::new(gpu::AdapterChoice::PreferHardware).map_err(|e| e.to_string()),
        )
    });
    let mut guard = cell
        .lock()
        .map_err(|_| IntegrateError::Device("the GPU context lock was poisoned".into()))?;
    match &mut *guard {
        Ok(ctx) => {
            let (results, _) = gpu::run(ctx, instances, dt_s)?;
            Ok((
                results,
                BackendInfo {
                    kind: "gpu-f32".into(),
                    description: ctx.describe(),
                },
            ))
        }
        Err(e) if backend == Backend::Auto => Ok(cpu(&format!(" (auto: no GPU adapter: {e})"))),
        Err(e) => Err(IntegrateError::NoAdapter(e.clone())),
    }
}
