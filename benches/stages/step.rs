//! Consumes the built-in dam break (at its `h = 0.05` and at `h = 0.025`)
//! and produces the benches of a whole `Simulation::step`. Each sample
//! restarts from the same state, ten steps after the start.

use std::time::Instant;

use criterion::{BenchmarkId, Criterion, Throughput};
use sparsph::{Scene, Simulation};

/// Registers the `step` group.
pub fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("step");
    for (label, overrides) in [("h=0.05", vec![]), ("h=0.025", vec!["h=0.025".to_string()])] {
        let scene = Scene::built_in("dam_break", &overrides).expect("the built-in scene loads");
        let mut sim = Simulation::new(&scene);
        for _ in 0..10 {
            sim.step();
        }
        let n = sim.particles().len();
        eprintln!("step dam_break {label}: N = {n}");
        group.throughput(Throughput::Elements(n as u64));
        group.bench_function(BenchmarkId::new("dam_break", label), |b| {
            b.iter_custom(|iters| {
                let mut s = sim.clone();
                let start = Instant::now();
                for _ in 0..iters {
                    s.step();
                }
                start.elapsed()
            })
        });
    }
    group.finish();
}
