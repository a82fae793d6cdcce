//! Consumes the fixtures, displaced by a small random step so that the cell
//! order really changes, and produces the benches of stage 1: the whole
//! `SpatialHash::sort` (keys, radix sort, permutation of every field) and
//! the raw `KeySorter::sort` on the key array alone.

use criterion::{BatchSize, BenchmarkId, Criterion};
use glam::DVec3;
use sparsph::Particles;
use sparsph::hash::sort::KeySorter;
use sparsph::random::SplitMix64;

use super::{Dist, H, fixture, sizes, tune};

/// Largest displacement per axis (m): a tenth of `h`, so that some
/// particles change cells and the rest keep their order.
const JITTER: f64 = 0.1 * H;

/// The fixture's cell-sorted particles, each moved by up to [`JITTER`] per
/// axis, still in the old order.
fn displaced(particles: &Particles, seed: u64) -> Particles {
    let mut p = particles.clone();
    let mut rng = SplitMix64::new(seed);
    for x in &mut p.position {
        *x += rng.point_in(DVec3::splat(-JITTER), DVec3::splat(JITTER));
    }
    p
}

/// Registers the `sort` group.
pub fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("sort");
    for n in sizes() {
        tune(&mut group, n);
        for dist in Dist::ALL {
            let fx = fixture(dist, n);
            let moved = displaced(&fx.particles, 0x50f7 + n as u64);
            let mut hash = fx.hash.clone();
            assert!(
                hash.clone().sort(&mut moved.clone()),
                "the displacement must change the order"
            );
            group.bench_function(
                BenchmarkId::new(format!("spatial_hash/{}", dist.name()), n),
                |b| {
                    b.iter_batched(
                        || moved.clone(),
                        |mut p| {
                            hash.sort(&mut p);
                            p
                        },
                        BatchSize::PerIteration,
                    )
                },
            );

            let geometry = *fx.hash.geometry();
            let keys: Vec<u64> = moved.position.iter().map(|&x| geometry.key_of(x)).collect();
            let mut sorter = KeySorter::default();
            let mut order = Vec::new();
            group.bench_function(
                BenchmarkId::new(format!("key_sorter/{}", dist.name()), n),
                |b| {
                    b.iter_batched(
                        || keys.clone(),
                        |mut k| {
                            sorter.sort(&mut k, &moved.id, &mut order);
                            k
                        },
                        BatchSize::PerIteration,
                    )
                },
            );
        }
    }
    group.finish();
}
