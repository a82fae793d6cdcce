//! Consumes the fixtures' sorted keys and produces the benches of stage 2:
//! `SpatialHash::build` (runs of equal keys, then the open-addressed table of
//! occupied cells).

use criterion::{BenchmarkId, Criterion};

use super::{Dist, fixture, sizes, tune};

/// Registers the `table_build` group.
pub fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("table_build");
    for n in sizes() {
        tune(&mut group, n);
        for dist in Dist::ALL {
            let mut hash = fixture(dist, n).hash.clone();
            group.bench_function(BenchmarkId::new(dist.name(), n), |b| {
                b.iter(|| hash.build())
            });
        }
    }
    group.finish();
}
