//! Consumes the spatial hash and produces, for each particle, the ranges of
//! cell-sorted particles that can lie within the interaction radius; the
//! density and force stages gather over them, and [`NeighborLists`] turns
//! them into explicit lists.

use std::ops::Range;

use glam::{DVec3, I64Vec3};
use rayon::prelude::*;

use crate::hash::{CellSize, SpatialHash, morton};

/// Particles per parallel task. Tasks are contiguous runs of cell-sorted
/// particles, so consecutive particles of a task mostly share a cell and its
/// stencil lookups.
pub const CHUNK: usize = 512;

/// The 27 cell offsets in the fixed order `z`, then `y`, then `x` from -1 to
/// 1; this order (with particle order inside a cell) fixes the order of
/// every sum, which keeps results independent of the thread count.
const OFFSETS: [I64Vec3; 27] = {
    let mut o = [I64Vec3::ZERO; 27];
    let mut n = 0;
    while n < 27 {
        o[n] = I64Vec3::new((n % 3) as i64 - 1, ((n / 3) % 3) as i64 - 1, (n / 9) as i64 - 1);
        n += 1;
    }
    o
};

/// Looks up the 27 cells around a particle's cell once and serves them to
/// every following particle of the same cell.
#[derive(Clone, Debug)]
pub struct StencilCache {
    key: Option<u64>,
    around: [Range<u32>; 27],
    selected: [Range<u32>; 27],
    selected_len: usize,
}

impl Default for StencilCache {
    fn default() -> Self {
        StencilCache {
            key: None,
            around: std::array::from_fn(|_| 0..0),
            selected: std::array::from_fn(|_| 0..0),
            selected_len: 0,
        }
    }
}

impl StencilCache {
    /// The candidate ranges of the particle at `x` with cell key `key`, in
    /// the fixed stencil order (some may be empty).
    #[inline]
    pub fn candidates(&mut self, hash: &SpatialHash, key: u64, x: DVec3) -> &[Range<u32>] {
        let geometry = &hash.geometry;
        if self.key != Some(key) {
            self.key = Some(key);
            // Keys of particles are at least one cell inside the Morton
            // range (`CellGeometry::key_of`), so every offset has a key.
            for (range, offset) in self.around.iter_mut().zip(OFFSETS) {
                let o = [offset.x as i8, offset.y as i8, offset.z as i8];
                *range = hash
                    .table()
                    .find(morton::offset_unchecked(key, o))
                    .unwrap_or(0..0);
            }
        }
        if geometry.cell_size == CellSize::H {
            &self.around
        } else {
            // Upper half of the cell on an axis: search offsets 0 and +1 there,
            // lower half: -1 and 0 (see `CellSize::TwoH`).
            let s = geometry.scaled(x);
            let upper = (s - s.floor()).cmpge(DVec3::splat(0.5));
            let wanted = |o: I64Vec3| {
                (0..3).all(|a| if upper.test(a) { o[a] >= 0 } else { o[a] <= 0 })
            };
            self.select(wanted);
            &self.selected[..self.selected_len]
        }
    }

    fn select(&mut self, wanted: impl Fn(I64Vec3) -> bool) {
        self.selected_len = 0;
        for (range, offset) in self.around.iter().zip(OFFSETS) {
            if !range.is_empty() && wanted(offset) {
                self.selected[self.selected_len] = range.clone();
                self.selected_len += 1;
            }
        }
    }
}

/// Calls `visit(i, candidates)` for every particle `i` in parallel and stores
/// the result in `out[i]`. `candidates` are the ranges of particles that can
/// lie within the radius of `i` (`i` itself included); `visit` applies the
/// exact distance test.
pub fn gather<T: Send>(
    hash: &SpatialHash,
    positions: &[DVec3],
    out: &mut [T],
    visit: impl Fn(usize, &[Range<u32>]) -> T + Sync,
) {
    assert_eq!(out.len(), positions.len());
    assert_eq!(hash.keys().len(), positions.len(), "hash built for other particles");
    out.par_chunks_mut(CHUNK).enumerate().for_each(|(c, chunk)| {
        let mut cache = StencilCache::default();
        let base = c * CHUNK;
        for (k, o) in chunk.iter_mut().enumerate() {
            let i = base + k;
            let candidates = cache.candidates(hash, hash.keys()[i], positions[i]);
            *o = visit(i, candidates);
        }
    });
}

/// The distance test every stage shares: `Some((x_i - x_j, r^2))` when
/// `r^2 < radius^2`, computed as `f32` from the `f64` difference.
#[inline(always)]
pub fn within(xi: DVec3, xj: DVec3, radius_squared: f32) -> Option<(glam::Vec3, f32)> {
    let d = (xi - xj).as_vec3();
    let r2 = d.length_squared();
    (r2 < radius_squared).then_some((d, r2))
}

/// Explicit neighbour lists in compressed sparse row form: the neighbours
/// of particle `i` (itself excluded), in stencil order, are
/// `indices[offsets[i]..offsets[i + 1]]`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct NeighborLists {
    /// `len + 1` offsets into `indices`.
    pub offsets: Vec<u32>,
    /// Neighbour indices (cell-sorted particle indices).
    pub indices: Vec<u32>,
}

impl NeighborLists {
    /// Builds the lists of every particle for interaction radius
    /// `hash.geometry.radius`.
    pub fn build(hash: &SpatialHash, positions: &[DVec3]) -> Self {
        let r2 = (hash.geometry.radius as f32).powi(2);
        let mut per_chunk: Vec<(Vec<u32>, Vec<u32>)> = Vec::new();
        positions
            .par_chunks(CHUNK)
            .enumerate()
            .map(|(c, chunk)| {
                let mut cache = StencilCache::default();
                let mut counts = Vec::with_capacity(chunk.len());
                let mut indices = Vec::new();
                for (k, &xi) in chunk.iter().enumerate() {
                    let i = c * CHUNK + k;
                    let before = indices.len();
                    for range in cache.candidates(hash, hash.keys()[i], xi) {
                        for j in range.clone() {
                            if j as usize != i && within(xi, positions[j as usize], r2).is_some() {
                                indices.push(j);
                            }
                        }
                    }
                    counts.push((indices.len() - before) as u32);
                }
                (counts, indices)
            })
            .collect_into_vec(&mut per_chunk);
        let total: usize = per_chunk.iter().map(|c| c.1.len()).sum();
        let mut lists = NeighborLists {
            offsets: Vec::with_capacity(positions.len() + 1),
            indices: Vec::with_capacity(total),
        };
        lists.offsets.push(0);
        for (counts, indices) in per_chunk {
            for n in counts {
                let last = *lists.offsets.last().unwrap();
                lists.offsets.push(last + n);
            }
            lists.indices.extend_from_slice(&indices);
        }
        lists
    }

    /// The neighbours of particle `i`.
    pub fn of(&self, i: usize) -> &[u32] {
        &self.indices[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }

    /// Number of directed pairs.
    pub fn pair_count(&self) -> usize {
        self.indices.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_cover_the_cube_once_in_zyx_order() {
        assert_eq!(OFFSETS[0], I64Vec3::new(-1, -1, -1));
        assert_eq!(OFFSETS[1], I64Vec3::new(0, -1, -1));
        assert_eq!(OFFSETS[13], I64Vec3::ZERO);
        assert_eq!(OFFSETS[26], I64Vec3::new(1, 1, 1));
        let mut all = OFFSETS.to_vec();
        all.sort_by_key(|o| (o.z, o.y, o.x));
        all.dedup();
        assert_eq!(all.len(), 27);
    }
}
