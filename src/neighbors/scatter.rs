//! Consumes lists that hold each pair once and the cells of the search that
//! built them, and produces sums over every pair from both of its sides:
//! each pair's two terms are computed together and added to both
//! particles, in parallel without a race and in an order no thread count
//! changes.
//!
//! The cells are grouped into cubic blocks of 2, 4 or 8 cells a side
//! (aligned on the Morton grid, so a block is a run of consecutive cells
//! and of consecutive particles), and the blocks coloured by their parity
//! on each axis: 8 colours. A particle lists only particles of the 27
//! cells around its own, so a block's pairs write to particles within one
//! cell of the block. Two blocks of one colour lie an even, non-zero
//! number of blocks apart on some axis, at least two cells, so what they
//! write is disjoint: the blocks of a colour run in parallel, the colours
//! one after another. A particle meets at most one block of each colour,
//! so its terms arrive in a fixed order: by colour, then within the block
//! in particle order, then in list order.
//!
//! This is the one module where `unsafe` is allowed: the blocks of a
//! colour write through one shared pointer, which the colouring makes
//! disjoint and debug builds check (each particle written by one block of
//! a colour at most).

#![allow(unsafe_code)]

use std::ops::{AddAssign, Range};

use rayon::prelude::*;

use super::NeighborLists;
use crate::hash::{CellHash, CellKey};

/// The particle ranges of the blocks of cells, by colour.
#[derive(Clone, Debug, Default)]
pub struct BlockColours {
    colours: [Vec<Range<u32>>; 8],
}

impl BlockColours {
    /// The blocks of the cells of `hash` (sorted and built), of the side
    /// [`block_side`] picks.
    pub(super) fn rebuild<K: CellKey>(&mut self, hash: &CellHash<K>) {
        self.rebuild_with_side(hash, block_side(hash.cells().len()));
    }

    /// The blocks of `side` cells a side (a power of two, at least 2).
    fn rebuild_with_side<K: CellKey>(&mut self, hash: &CellHash<K>, side: i64) {
        debug_assert!(side >= 2 && (side as u64).is_power_of_two());
        let (cells, starts) = (hash.cells(), hash.starts());
        self.colours.iter_mut().for_each(Vec::clear);
        let block = |c: usize| cells[c].decode().div_euclid(glam::I64Vec3::splat(side));
        let mut c = 0;
        while c < cells.len() {
            let b = block(c);
            let mut end = c + 1;
            while end < cells.len() && block(end) == b {
                end += 1;
            }
            let colour = (b.x & 1) | (b.y & 1) << 1 | (b.z & 1) << 2;
            self.colours[colour as usize].push(starts[c]..starts[end]);
            c = end;
        }
    }

    /// Bytes held.
    pub(super) fn allocated_bytes(&self) -> usize {
        self.colours
            .iter()
            .map(|c| c.capacity() * size_of::<Range<u32>>())
            .sum()
    }
}

/// The side (cells) of the blocks for `cells` occupied cells: the largest
/// of 8, 4 and 2 that still makes about 128 blocks (16 a colour), so that
/// the blocks of a colour share the threads evenly. Larger blocks touch
/// fewer cells outside themselves: each colour reads and writes its blocks
/// and a one-cell shell around them, `((s + 2) / s)^3` times their cells,
/// so the 8 colours together pass over the particles about 8 times with
/// blocks of 2, 3.4 times with 4 and 2 times with 8. At 3 295 500
/// particles (the dam break at `h = 0.005`, from rest) the step took 312,
/// 275 and 262 ms with blocks of 2, 4 and 8; at 213 616 in the developed
/// flow 20.5, 20.5 and 25.4 ms (27 blocks of 8, too few to share).
fn block_side(cells: usize) -> i64 {
    [8, 4]
        .into_iter()
        .find(|&s: &i64| cells as i64 >= 128 * s * s * s)
        .unwrap_or(2)
}

/// `out`, written by the blocks of one colour at once.
struct Shared<T> {
    start: *mut T,
    len: usize,
}

// SAFETY: the blocks of one colour write disjoint elements (see the
// module's opening), and `T: Send` lets the values move between threads.
unsafe impl<T: Send> Sync for Shared<T> {}

impl<T: Copy + AddAssign> Shared<T> {
    /// `out[k] += value`.
    ///
    /// # Safety
    /// No other thread reads or writes `out[k]` until the colour ends.
    #[inline(always)]
    unsafe fn add(&self, k: usize, value: T) {
        assert!(k < self.len, "a listed particle outside the lists");
        // SAFETY: `k` is in bounds (checked above) and, by the caller's
        // contract, written by this thread alone during this colour.
        unsafe { *self.start.add(k) += value };
    }
}

impl NeighborLists {
    /// With lists of each pair once: adds, for every listed pair `(i, j)`,
    /// `pair(&setup(i), j)`'s two terms, the first to `out[i]` and the
    /// second to `out[j]` (`None` adds nothing), in the fixed order of
    /// [`BlockColours`]; `out` holds each particle's own term on entry.
    pub fn scatter<T, S>(
        &self,
        out: &mut [T],
        setup: impl Fn(usize) -> S + Sync,
        pair: impl Fn(&S, usize) -> Option<(T, T)> + Sync,
    ) where
        T: Copy + Default + AddAssign + Send,
    {
        assert!(self.once, "the lists hold every pair twice");
        assert_eq!(out.len(), self.len, "lists built for other particles");
        #[cfg(debug_assertions)]
        let writers = Writers::new(out.len());
        let shared = Shared {
            start: out.as_mut_ptr(),
            len: out.len(),
        };
        for colour in &self.colours.colours {
            colour.par_iter().enumerate().for_each(|(_b, block)| {
                for i in block.start as usize..block.end as usize {
                    let s = setup(i);
                    let mut own = T::default();
                    for j in self.of(i) {
                        let j = j as usize;
                        if let Some((to_i, to_j)) = pair(&s, j) {
                            own += to_i;
                            #[cfg(debug_assertions)]
                            writers.claim(j, _b);
                            // SAFETY: `j` is listed by `i`, so it lies
                            // within one cell of this block, which no other
                            // block of this colour reaches.
                            unsafe { shared.add(j, to_j) };
                        }
                    }
                    #[cfg(debug_assertions)]
                    writers.claim(i, _b);
                    // SAFETY: `i` lies in this block.
                    unsafe { shared.add(i, own) };
                }
            });
            #[cfg(debug_assertions)]
            writers.clear();
        }
    }
}

/// Debug builds: which block of the running colour wrote each particle.
#[cfg(debug_assertions)]
struct Writers(Vec<std::sync::atomic::AtomicUsize>);

#[cfg(debug_assertions)]
impl Writers {
    const NONE: usize = usize::MAX;

    fn new(n: usize) -> Self {
        Writers(
            (0..n)
                .map(|_| std::sync::atomic::AtomicUsize::new(Self::NONE))
                .collect(),
        )
    }

    /// Records that `block` writes `k`; panics if another block of the
    /// colour did.
    fn claim(&self, k: usize, block: usize) {
        use std::sync::atomic::Ordering::Relaxed;
        let before = self.0[k].swap(block, Relaxed);
        assert!(
            before == Self::NONE || before == block,
            "blocks {before} and {block} of one colour both write particle {k}"
        );
    }

    fn clear(&self) {
        use std::sync::atomic::Ordering::Relaxed;
        self.0.iter().for_each(|w| w.store(Self::NONE, Relaxed));
    }
}

#[cfg(test)]
mod tests {
    use glam::DVec3;

    use super::*;
    use crate::Particles;
    use crate::hash::table::TableConfig;
    use crate::hash::{CellGeometry, CellSize, SpatialHash};
    use crate::random::SplitMix64;

    /// A random cloud and a lattice block, sorted, with lists of each pair
    /// once and with every pair twice.
    fn lists(cell_size: CellSize) -> (NeighborLists, NeighborLists, SpatialHash) {
        let mut rng = SplitMix64::new(11);
        let mut points: Vec<DVec3> = (0..3000)
            .map(|_| rng.point_in(DVec3::ZERO, DVec3::splat(2.0)))
            .collect();
        for i in 0..12 {
            for j in 0..12 {
                for k in 0..12 {
                    points.push(
                        DVec3::new(3.0, 0.0, 0.0) + DVec3::new(i as f64, j as f64, k as f64) * 0.04,
                    );
                }
            }
        }
        let geometry = CellGeometry::new(DVec3::splat(1.0), 0.1, cell_size);
        let mut hash = SpatialHash::new(geometry, TableConfig::default());
        let mut particles = Particles::at_rest(points);
        hash.sort(&mut particles);
        hash.build();
        let mut once = NeighborLists::default();
        once.set_each_pair_once(true);
        once.rebuild(&hash, &particles.position);
        let twice = NeighborLists::build(&hash, &particles.position);
        (once, twice, hash)
    }

    #[test]
    fn blocks_of_one_colour_write_disjoint_particles() {
        for (cell_size, side) in [CellSize::TwoH, CellSize::H]
            .into_iter()
            .flat_map(|c| [2, 4, 8].map(|s| (c, s)))
        {
            let (mut once, _, hash) = lists(cell_size);
            let SpatialHash::Narrow(h) = &hash else {
                unreachable!("the cloud fits 64-bit keys")
            };
            once.colours.rebuild_with_side(h, side);
            let cell_size = format!("{cell_size:?}, blocks of {side}");
            let mut blocks = 0;
            for colour in &once.colours.colours {
                let mut writer = vec![usize::MAX; once.len()];
                for (b, block) in colour.iter().enumerate() {
                    for i in block.start as usize..block.end as usize {
                        for k in once.of(i).into_iter().map(|j| j as usize).chain([i]) {
                            assert!(
                                writer[k] == usize::MAX || writer[k] == b,
                                "{cell_size}: blocks {} and {b} both write {k}",
                                writer[k]
                            );
                            writer[k] = b;
                        }
                    }
                }
                blocks += colour.len();
            }
            assert!(blocks > 8, "{cell_size}: only {blocks} blocks");
        }
    }

    /// Counting each pair from both sides gives every particle the length
    /// of its whole list, on any number of threads.
    #[test]
    fn the_scatter_adds_each_pair_to_both_sides() {
        let (once, twice, _) = lists(CellSize::TwoH);
        let count = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut out = vec![0u32; once.len()];
            pool.install(|| once.scatter(&mut out, |_| (), |_, _| Some((1, 1))));
            out
        };
        let whole: Vec<u32> = (0..twice.len()).map(|i| twice.of(i).len() as u32).collect();
        assert_eq!(count(1), whole);
        assert_eq!(count(3), whole);
        assert_eq!(2 * once.pair_count(), twice.pair_count());
    }
}
