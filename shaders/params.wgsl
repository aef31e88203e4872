// The instance's parameters (src/model/params.rs compiled into Plant<f32>, packed by
// src/integrate/gpu/layout.rs): every parameter lives at params[instance * P_STRIDE + P_NAME].
// Read through P(k), generated with load_params by src/integrate/gpu/codegen.rs (the shader variant
// decides whether P reads a private copy or the storage buffer).

@group(0) @binding(0) var<storage, read> params: array<f32>;
