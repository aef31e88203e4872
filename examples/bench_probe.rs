fn main() {
    let mut ctx = sweep::integrate::gpu::GpuContext::new(
        sweep::integrate::gpu::AdapterChoice::PreferHardware,
    )
    .ok();
    let rows = sweep::bench::run(ctx.as_mut(), &[1000, 10000], 2000, 1e-4, 100000);
    println!("{}", sweep::bench::table(&rows));
}
