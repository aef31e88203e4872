// The instance's parameters (src/model/params.rs compiled into Plant<f32>, packed by
// src/integrate/gpu/layout.rs): every parameter lives at params[instance * P_STRIDE + P_NAME].
// Read through P(k), generated with load_params by src/integrate/gpu/codegen.rs (the shader variant
// decides whether P reads a private copy or the storage buffer). A slip look-up table (TABLE_W,
// TABLE_S, TABLE_POINTS slots) ends the block and is always read from the storage buffer, PT(k).

@group(0) @binding(0) var<storage, read> params: array<f32>;
