//! Consumes the fixtures (with their accelerations) and produces the benches
//! of the integration stage: `integrate::leapfrog_step` with its walls in a
//! reflecting box. Each sample restarts from
//! the fixture, so the state drifts only over one sample.

use std::time::{Duration, Instant};

use criterion::{BenchmarkId, Criterion};
use sparsph::integrate;

use super::{DT, Dist, fixture, sizes, tune};

/// Registers the `integrate` group.
pub fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("integrate");
    for n in sizes() {
        tune(&mut group, n);
        for dist in Dist::ALL {
            let fx = fixture(dist, n);
            let mut escaped = Vec::new();
            group.bench_function(BenchmarkId::new(dist.name(), n), |b| {
                b.iter_custom(|iters| {
                    let mut p = fx.particles.clone();
                    let start = Instant::now();
                    let mut gone = 0;
                    for _ in 0..iters {
                        gone += integrate::leapfrog_step(&mut p, DT, DT, &fx.walls, &mut escaped);
                    }
                    let elapsed: Duration = start.elapsed();
                    assert_eq!(gone, 0, "reflecting walls let no particle out");
                    elapsed
                })
            });
        }
    }
    group.finish();
}
