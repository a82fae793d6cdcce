//! Consumes the spatial hash and the cell-sorted positions and produces each
//! particle's list of neighbours within the interaction radius, which the
//! density and force stages gather over.

use std::ops::Range;

use glam::{DVec3, I64Vec3};
use rayon::prelude::*;

use crate::hash::stats::{LookupCounts, LookupRecorder, NoCount};
use crate::hash::{CellSize, SpatialHash, morton};
use crate::scene::Slip;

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
        o[n] = I64Vec3::new(
            (n % 3) as i64 - 1,
            ((n / 3) % 3) as i64 - 1,
            (n / 9) as i64 - 1,
        );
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
        self.candidates_recording(hash, key, x, &mut NoCount)
    }

    /// Like [`StencilCache::candidates`], and reports each table lookup it
    /// makes (27 per new cell) to `recorder`.
    #[inline]
    pub fn candidates_recording<R: LookupRecorder>(
        &mut self,
        hash: &SpatialHash,
        key: u64,
        x: DVec3,
        recorder: &mut R,
    ) -> &[Range<u32>] {
        let geometry = &hash.geometry;
        if self.key != Some(key) {
            self.key = Some(key);
            // Keys of particles are at least one cell inside the Morton
            // range (`CellGeometry::key_of`), so every offset has a key.
            for (range, offset) in self.around.iter_mut().zip(OFFSETS) {
                let o = [offset.x as i8, offset.y as i8, offset.z as i8];
                let neighbour = morton::offset_unchecked(key, o);
                *range = if !R::COUNTS {
                    hash.table().find(neighbour).unwrap_or(0..0)
                } else {
                    let (found, probes) = hash.table().find_counting(neighbour);
                    recorder.record(found.is_some(), probes);
                    found.unwrap_or(0..0)
                };
            }
        }
        if geometry.cell_size == CellSize::H {
            &self.around
        } else {
            // Upper half of the cell on an axis: search offsets 0 and +1 there,
            // lower half: -1 and 0 (see `CellSize::TwoH`).
            let s = geometry.scaled(x);
            let upper = (s - s.floor()).cmpge(DVec3::splat(0.5));
            let wanted =
                |o: I64Vec3| (0..3).all(|a| if upper.test(a) { o[a] >= 0 } else { o[a] <= 0 });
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

/// The mirror images of the fluid across the reflecting walls near a
/// particle: for each wall within the support radius, positions mirrored
/// across it, and across every pair and triple of such walls on different
/// axes (edges and corners). Mirrored particles keep their density and
/// pressure and have their wall-normal velocity reversed: the classic ghost
/// particles of a free-slip wall (Libersky et al. 1993; Colagrossi & Landrini
/// 2003). On a lattice that starts half a spacing from the wall, the mirror
/// images continue the lattice exactly, so a particle at a wall has the same
/// density as one inside.
#[derive(Clone, Copy, Debug, Default)]
pub struct MirrorImages {
    images: [[Option<(f64, Slip)>; 3]; 7],
    len: usize,
}

impl MirrorImages {
    /// The images for a particle at `x`, from the walls within `reach` of it.
    pub fn near(x: DVec3, walls: &[crate::scene::Plane], reach: f64) -> Self {
        let mut all = [[None; 3]; 8];
        let mut len = 1; // all[0] is the identity, dropped at the end
        for w in walls {
            if w.distance(x) >= reach {
                continue;
            }
            // Mirror each image found so far (not the ones this wall adds).
            let existing = len;
            for k in 0..existing {
                if all[k][w.axis].is_none() && len < 8 {
                    let mut image = all[k];
                    image[w.axis] = Some((w.offset, w.slip));
                    all[len] = image;
                    len += 1;
                }
            }
        }
        let mut images = [[None; 3]; 7];
        images[..len - 1].copy_from_slice(&all[1..len]);
        MirrorImages {
            images,
            len: len - 1,
        }
    }

    /// True when no wall is near.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Each image as a pair of maps: of a position, and of a velocity.
    pub fn iter(&self) -> impl Iterator<Item = Mirror> + '_ {
        self.images[..self.len]
            .iter()
            .map(|&planes| Mirror { planes })
    }
}

/// One mirror image: reflection across up to one plane per axis.
#[derive(Clone, Copy, Debug)]
pub struct Mirror {
    planes: [Option<(f64, Slip)>; 3],
}

impl Mirror {
    /// The mirrored position.
    #[inline]
    pub fn position(&self, mut x: DVec3) -> DVec3 {
        for (axis, plane) in self.planes.iter().enumerate() {
            if let Some((b, _)) = plane {
                x[axis] = 2.0 * b - x[axis];
            }
        }
        x
    }

    /// The mirrored velocity: across a free-slip plane the wall-normal
    /// component is reversed, across a no-slip plane the whole velocity.
    #[inline]
    pub fn velocity(&self, mut v: glam::Vec3) -> glam::Vec3 {
        for (axis, plane) in self.planes.iter().enumerate() {
            match plane {
                Some((_, Slip::Free)) => v[axis] = -v[axis],
                Some((_, Slip::NoSlip)) => v = -v,
                None => {}
            }
        }
        v
    }
}

/// The distance test every stage shares: `Some((x_i - x_j, r^2))` when
/// `r^2 < radius^2`, computed as `f32` from the `f64` difference.
#[inline(always)]
pub fn within(xi: DVec3, xj: DVec3, radius_squared: f32) -> Option<(glam::Vec3, f32)> {
    let d = (xi - xj).as_vec3();
    let r2 = d.length_squared();
    (r2 < radius_squared).then_some((d, r2))
}

/// The neighbours of every particle, rebuilt each step from the hash and
/// then read by the density and force stages.
///
/// Particles are split into tasks of [`CHUNK`] consecutive (cell-sorted)
/// particles; each task owns its lists in compressed sparse row form, so the
/// lists are built in parallel without locks and kept between steps without
/// reallocating. The neighbours of particle `i` (itself excluded) are in the
/// fixed stencil order, then particle order, so every sum over them has the
/// same order on any number of threads.
#[derive(Clone, Debug, Default)]
pub struct NeighborLists {
    chunks: Vec<ChunkLists>,
    len: usize,
}

#[derive(Clone, Debug, Default)]
struct ChunkLists {
    /// `offsets[k]..offsets[k + 1]` index `indices` for local particle `k`.
    offsets: Vec<u32>,
    indices: Vec<u32>,
}

impl NeighborLists {
    /// The lists of every particle for interaction radius
    /// `hash.geometry.radius`.
    pub fn build(hash: &SpatialHash, positions: &[DVec3]) -> Self {
        let mut lists = NeighborLists::default();
        lists.rebuild(hash, positions);
        lists
    }

    /// Rebuilds the lists in place for new positions (the hash must have
    /// been built for them).
    pub fn rebuild(&mut self, hash: &SpatialHash, positions: &[DVec3]) {
        self.rebuild_recording::<NoCount>(hash, positions);
    }

    /// Like [`NeighborLists::rebuild`], and counts every table lookup of the
    /// pass (hits and misses with their probe lengths). The lookups are the
    /// pass's own: 27 per cell a task meets (a cell split between two tasks
    /// is looked up by both).
    pub fn rebuild_counting(&mut self, hash: &SpatialHash, positions: &[DVec3]) -> LookupCounts {
        self.rebuild_recording::<LookupCounts>(hash, positions)
    }

    fn rebuild_recording<R: LookupRecorder + Default + Send>(
        &mut self,
        hash: &SpatialHash,
        positions: &[DVec3],
    ) -> R {
        let n = positions.len();
        assert_eq!(hash.keys().len(), n, "hash built for other particles");
        let r2 = (hash.geometry.radius as f32).powi(2);
        self.chunks
            .resize_with(n.div_ceil(CHUNK), ChunkLists::default);
        self.len = n;
        let recorders: Vec<R> = self
            .chunks
            .par_iter_mut()
            .enumerate()
            .map(|(c, list)| {
                let mut recorder = R::default();
                list.offsets.clear();
                list.indices.clear();
                list.offsets.push(0);
                let mut cache = StencilCache::default();
                for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                    let xi = positions[i];
                    let key = hash.keys()[i];
                    for range in cache.candidates_recording(hash, key, xi, &mut recorder) {
                        for j in range.clone() {
                            if j as usize != i && within(xi, positions[j as usize], r2).is_some() {
                                list.indices.push(j);
                            }
                        }
                    }
                    list.offsets.push(list.indices.len() as u32);
                }
                recorder
            })
            .collect();
        // Merged in task order, so the totals do not depend on the threads.
        recorders.into_iter().fold(R::default(), |mut all, r| {
            all.merge(r);
            all
        })
    }

    /// Calls `visit(i, neighbours_of_i)` for every particle in parallel and
    /// stores the result in `out[i]`.
    pub fn gather<T: Send>(&self, out: &mut [T], visit: impl Fn(usize, &[u32]) -> T + Sync) {
        assert_eq!(out.len(), self.len, "lists built for other particles");
        out.par_chunks_mut(CHUNK)
            .zip(self.chunks.par_iter())
            .enumerate()
            .for_each(|(c, (chunk, list))| {
                for (k, o) in chunk.iter_mut().enumerate() {
                    let range = list.offsets[k] as usize..list.offsets[k + 1] as usize;
                    *o = visit(c * CHUNK + k, &list.indices[range]);
                }
            });
    }

    /// The neighbours of particle `i`.
    pub fn of(&self, i: usize) -> &[u32] {
        let list = &self.chunks[i / CHUNK];
        let k = i % CHUNK;
        &list.indices[list.offsets[k] as usize..list.offsets[k + 1] as usize]
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when there is no particle.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Number of directed pairs.
    pub fn pair_count(&self) -> usize {
        self.chunks.iter().map(|c| c.indices.len()).sum()
    }

    /// Bytes held by the lists.
    pub fn allocated_bytes(&self) -> usize {
        self.chunks
            .iter()
            .map(|c| (c.offsets.capacity() + c.indices.capacity()) * size_of::<u32>())
            .sum::<usize>()
            + self.chunks.capacity() * size_of::<ChunkLists>()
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
