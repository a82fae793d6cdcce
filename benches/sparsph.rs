//! Consumes the sparsph library and produces criterion benchmarks of every
//! pipeline stage (sort, table build, neighbours, density, forces, integrate,
//! whole step) at 10^4 to 10^6 particles, dense and sparse, plus the thread,
//! position-precision, pair-symmetry and particle-order comparisons.
//! `SPARSPH_BENCH_MAX_N` caps the size.

mod stages;

criterion::criterion_group! {
    name = benches;
    config = stages::config();
    targets =
        stages::sort::bench,
        stages::table_build::bench,
        stages::neighbors::bench,
        stages::density::bench,
        stages::forces::bench,
        stages::integrate::bench,
        stages::step::bench,
        stages::threads::bench,
        stages::position_precision::bench,
        stages::pair_symmetry::bench,
        stages::particle_order::bench,
}
criterion::criterion_main!(benches);
