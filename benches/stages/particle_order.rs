//! Consumes the fixtures (particles in Morton cell order, with their
//! neighbour lists) and produces the cost of the particle order for the
//! stages that gather over the lists: the poly6 density sum over the same
//! lists with the particles in Morton order of their cells (the simulator's)
//! and relabelled into Hilbert order of their cells (`hash::order::hilbert`),
//! which keeps consecutive cells face-adjacent.

use criterion::{BenchmarkId, Criterion};
use glam::DVec3;
use rayon::prelude::*;
use sparsph::hash::order;
use sparsph::neighbors::{CHUNK, NeighborLists};

use super::{Csr, Dist, fixture, sizes, tune};

/// The lists of `lists` for the particles relabelled by `order` (new index
/// `a` is old index `order[a]`), each list in its original order.
fn relabelled(lists: &NeighborLists, order: &[u32]) -> Csr {
    let mut inverse = vec![0u32; order.len()];
    for (a, &i) in order.iter().enumerate() {
        inverse[i as usize] = a as u32;
    }
    let mut csr = Csr {
        offsets: vec![0],
        indices: Vec::with_capacity(lists.pair_count()),
    };
    for &i in order {
        csr.indices.extend(
            lists
                .of(i as usize)
                .into_iter()
                .map(|j| inverse[j as usize]),
        );
        csr.offsets.push(csr.indices.len() as u32);
    }
    csr
}

/// The poly6 sum over `csr` (self term included), in parallel chunks.
fn density(csr: &Csr, x: &[DVec3], h2: f32, scale: f32, out: &mut [f32]) {
    out.par_chunks_mut(CHUNK)
        .enumerate()
        .for_each(|(c, chunk)| {
            for (k, o) in chunk.iter_mut().enumerate() {
                let i = c * CHUNK + k;
                let xi = x[i];
                let mut sum = h2 * h2 * h2;
                for &j in &csr.indices[csr.of(i)] {
                    let z = h2 - (xi - x[j as usize]).as_vec3().length_squared();
                    sum += z * z * z;
                }
                *o = scale * sum;
            }
        });
}

/// Registers the `particle_order` group.
pub fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("particle_order");
    for n in sizes() {
        tune(&mut group, n);
        for dist in Dist::ALL {
            let fx = fixture(dist, n);
            let x = &fx.particles.position;
            let identity: Vec<u32> = (0..n as u32).collect();
            let morton = relabelled(&fx.lists, &identity);
            let mut hilbert_order = identity.clone();
            hilbert_order
                .sort_by_key(|&i| order::hilbert(fx.hash.geometry().cell_of(x[i as usize])));
            let hilbert = relabelled(&fx.lists, &hilbert_order);
            let x_hilbert: Vec<DVec3> = hilbert_order.iter().map(|&i| x[i as usize]).collect();
            let kernel = &fx.force.kernel;
            let (h2, scale) = (kernel.radius_squared, fx.force.mass * kernel.poly6);
            let mut a = vec![0.0f32; n];
            let mut b = vec![0.0f32; n];
            density(&morton, x, h2, scale, &mut a);
            density(&hilbert, &x_hilbert, h2, scale, &mut b);
            let same = hilbert_order
                .iter()
                .enumerate()
                .all(|(k, &i)| b[k] == a[i as usize]);
            assert!(same, "the same sums in either order");
            let name = |what: &str| BenchmarkId::new(format!("{what}/{}", dist.name()), n);
            group.bench_function(name("morton"), |bch| {
                bch.iter(|| density(&morton, x, h2, scale, &mut a))
            });
            group.bench_function(name("hilbert"), |bch| {
                bch.iter(|| density(&hilbert, &x_hilbert, h2, scale, &mut b))
            });
        }
    }
    group.finish();
}
