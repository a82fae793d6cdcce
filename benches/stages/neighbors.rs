//! Consumes the fixtures and produces the benches of the neighbour stage:
//! `NeighborLists::rebuild` (in place, what a step runs) and
//! `NeighborLists::build` (fresh) over the hash at every size, and at 10^4
//! particles a naive all-pairs count with the same distance test.

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, SamplingMode};
use glam::DVec3;
use rayon::prelude::*;
use sparsph::neighbors::{NeighborLists, within};

use super::{Dist, H, NAIVE_SIZE, capped, fixture, sizes, tune};

/// Directed neighbour pairs (`i != j`, `r < h`) by testing every pair, in
/// parallel over `i`.
fn naive_pairs(positions: &[DVec3], radius_squared: f32) -> usize {
    positions
        .par_iter()
        .enumerate()
        .map(|(i, &xi)| {
            positions
                .iter()
                .enumerate()
                .filter(|&(j, &xj)| j != i && within(xi, xj, radius_squared).is_some())
                .count()
        })
        .sum()
}

/// Registers the `neighbors` group.
pub fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("neighbors");
    for n in sizes() {
        tune(&mut group, n);
        for dist in Dist::ALL {
            let fx = fixture(dist, n);
            let mut lists = fx.lists.clone();
            group.bench_function(
                BenchmarkId::new(format!("rebuild/{}", dist.name()), n),
                |b| b.iter(|| lists.rebuild(&fx.hash, &fx.particles.position)),
            );
            group.bench_function(BenchmarkId::new(format!("build/{}", dist.name()), n), |b| {
                b.iter(|| NeighborLists::build(&fx.hash, &fx.particles.position))
            });
        }
    }
    // Last, because its 10 flat samples stay set for the rest of the group.
    let n = capped(NAIVE_SIZE);
    tune(&mut group, n);
    group.sample_size(10);
    group.sampling_mode(SamplingMode::Flat);
    let r2 = (H as f32).powi(2);
    for dist in Dist::ALL {
        let fx = fixture(dist, n);
        let hashed = fx.lists.pair_count();
        let naive = naive_pairs(&fx.particles.position, r2);
        assert_eq!(
            hashed,
            naive,
            "{}: hashed and naive pair counts differ",
            dist.name()
        );
        eprintln!("neighbors {} n={n}: {hashed} directed pairs", dist.name());
        group.bench_function(BenchmarkId::new(format!("naive/{}", dist.name()), n), |b| {
            b.iter(|| naive_pairs(black_box(&fx.particles.position), r2))
        });
    }
    group.finish();
}
