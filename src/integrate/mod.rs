//! Integration backends. The model never learns which one runs it: [`integrate`] takes prepared
//! instances and a backend choice and returns one [`InstanceResult`] per instance, in order.

pub mod cpu;
pub mod gpu;
pub mod step_size;
pub mod tableau;

use serde::{Deserialize, Serialize};

use crate::metrics::InstanceResult;
use crate::scenario::Instance;

/// The step: given, or chosen by [`step_size::choose_step`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StepSize {
    Auto,
    Fixed(f64),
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

/// Integrates all `instances` with step `dt_s` on the chosen backend. `Auto` takes a hardware adapter
/// if present, else a software one, else the CPU reference, and says which in [`BackendInfo`].
pub fn integrate(instances: &[Instance], dt_s: f64, backend: Backend) -> Result<(Vec<InstanceResult>, BackendInfo), IntegrateError> {
    let cpu = || {
        (
            cpu::run_all::<f64>(instances, dt_s),
            BackendInfo { kind: "cpu-f64".into(), description: format!("rayon, {} threads", rayon::current_num_threads()) },
        )
    };
    match backend {
        Backend::Cpu => Ok(cpu()),
        Backend::Gpu | Backend::Auto => match gpu::GpuContext::new(gpu::AdapterChoice::PreferHardware) {
            Ok(mut ctx) => {
                let (results, _) = gpu::run(&mut ctx, instances, dt_s)?;
                Ok((results, BackendInfo { kind: "gpu-f32".into(), description: ctx.describe() }))
            }
            Err(e) if backend == Backend::Auto => {
                eprintln!("backend auto: {e}; using the CPU reference");
                Ok(cpu())
            }
            Err(e) => Err(e),
        },
    }
}
