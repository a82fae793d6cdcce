//! Consumes the cell-sorted positions and the spatial hash of a dense scene
//! (cells of several particles each) and produces the neighbour lists of one
//! task by the blocked search: cell-local `f32` coordinates, the cells a
//! particle's reach meets, and distance tests a block of candidates at a
//! time. The lists are exactly those of [`within`].

use std::ops::Range;

use glam::{DVec3, Vec4};
use rayon::prelude::*;

use super::packed::{ChunkLists, with_flat};
use super::{CHUNK, StencilCache, next_along_x, within};
use crate::hash::stats::LookupRecorder;
use crate::hash::{CellGeometry, CellHash, CellKey, OFFSETS, floor};
use crate::particles::Scratch;

/// Candidates are tested in blocks of this many consecutive particles, so
/// that the distance tests of a block compile to vector instructions.
const LANES: usize = 4;

/// A cell is skipped when the distance from the particle to the box of the
/// cell's particles, in cell units, is at least `radius / cell_side * (1 +
/// PRUNE_SLACK)`. Every pair the `f32` test of [`within`] accepts is closer
/// than `radius * (1 + 3e-7)`; cell-local coordinates are the `f32`
/// roundings of the exact ones (error below `3e-7` cells, for coordinates
/// of magnitude up to `2^30` cells, the wide keys' limit; below `1e-7` in
/// the narrow range), and the box and the gap to it are computed from them
/// in `f32` (a few more roundings of values below 3), so the computed gap
/// exceeds the true one by less than `2e-6` cells, below the slack: a
/// skipped cell never holds a neighbour, and the lists are those of the
/// full stencil.
const PRUNE_SLACK: f64 = 1e-5;

/// Particles per occupied cell, on average, from which the lists are built
/// by [`Pass`] (blocks of [`LANES`] candidates per stencil cell) rather than
/// one candidate at a time (`exact_chunk`). Both give the same lists.
pub(super) const MIN_OCCUPANCY: usize = 4;

/// Relative width of the band around the squared radius in which the quick
/// test in cell-local `f32` coordinates defers to [`within`]. The quick
/// squared distance (cell units, each coordinate below 2 in magnitude)
/// differs from the exact one by less than `1e-5` of the squared radius in
/// the narrow range (about 8 `f32` roundings of coordinates below 2, plus
/// cell coordinates that round by less than `1e-9` cells) and by less than
/// `3e-5` up to the wide keys' limit of `2^30` cells (coordinates off by up
/// to `3e-7` cells), so outside the band both tests
/// agree and inside it the exact test decides: the lists are exactly those
/// of [`within`].
const BAND: f64 = 1e-4;

/// For each 4-bit lane mask, its set lanes in increasing order (the rest
/// zero) and their number, so that a block's accepted candidates are
/// written with one store.
const COMPRESS: [([u32; LANES], usize); 1 << LANES] = {
    let mut t = [([0u32; LANES], 0); 1 << LANES];
    let mut m = 0;
    while m < 1 << LANES {
        let mut n = 0;
        let mut l = 0;
        while l < LANES {
            if m & (1 << l) != 0 {
                t[m].0[n] = l as u32;
                n += 1;
            }
            l += 1;
        }
        t[m].1 = n;
        m += 1;
    }
    t
};

/// Every particle's position inside its cell, in cell units and `f32`
/// (structure of arrays, padded with [`LANES`] - 1 far entries so that a
/// block may start at any particle): `scaled(x) - floor(scaled(x))`. Held
/// in the simulation's [`Scratch`], 12 bytes a particle.
#[derive(Clone, Copy, Debug)]
pub(super) struct Local<'a> {
    x: &'a [f32],
    y: &'a [f32],
    z: &'a [f32],
}

impl<'a> Local<'a> {
    /// The coordinates of `positions`, written into `scratch`.
    pub(super) fn fill(
        scratch: &'a mut Scratch,
        geometry: &CellGeometry,
        positions: &[DVec3],
    ) -> Self {
        let geometry = *geometry;
        let n = positions.len();
        let m = n + LANES - 1;
        let (x, rest) = scratch.slice::<f32>(3 * m).split_at_mut(m);
        let (y, z) = rest.split_at_mut(m);
        for axis in [&mut *x, &mut *y, &mut *z] {
            axis[n..].fill(f32::INFINITY);
        }
        x[..n]
            .par_chunks_mut(CHUNK)
            .zip(y[..n].par_chunks_mut(CHUNK))
            .zip(z[..n].par_chunks_mut(CHUNK))
            .zip(positions.par_chunks(CHUNK))
            .for_each(|(((x, y), z), p)| {
                for (((x, y), z), p) in x.iter_mut().zip(y).zip(z).zip(p) {
                    let s = geometry.scaled(*p);
                    *x = (s.x - floor(s.x)) as f32;
                    *y = (s.y - floor(s.y)) as f32;
                    *z = (s.z - floor(s.z)) as f32;
                }
            });
        Local { x, y, z }
    }
}

/// Vectors of [`LANES`] stencil cells that cover the 27.
const STENCIL_BLOCKS: usize = 27usize.div_ceil(LANES);

/// The boxes of the particles of the 27 cells around one cell, per axis,
/// in the home cell's units (the stencil offset added), in stencil order; an
/// empty cell (and the padding after the 27th) has the empty box from
/// `+inf` to `-inf`, which no reach meets.
struct StencilBoxes<K: CellKey> {
    /// Cell whose stencil this is.
    key: Option<K>,
    lo: [[f32; LANES * STENCIL_BLOCKS]; 3],
    hi: [[f32; LANES * STENCIL_BLOCKS]; 3],
    cells: CellBoxes,
}

impl<K: CellKey> Default for StencilBoxes<K> {
    fn default() -> Self {
        StencilBoxes {
            key: None,
            lo: [[f32::INFINITY; LANES * STENCIL_BLOCKS]; 3],
            hi: [[f32::NEG_INFINITY; LANES * STENCIL_BLOCKS]; 3],
            cells: CellBoxes::default(),
        }
    }
}

impl<K: CellKey> StencilBoxes<K> {
    /// Makes these the boxes of the cells `around` cell `key` (their ranges,
    /// in stencil order, as [`StencilCache`] gives them).
    fn update(&mut self, local: &Local<'_>, key: K, around: &[Range<u32>; 27]) {
        let previous = self.key.replace(key);
        if previous == Some(key) {
            return;
        }
        let slots = if next_along_x(previous, key) {
            // The next cell along x: two thirds of the stencil move by one
            // slot, one cell nearer on x.
            for (a, shift) in [(0, 1.0), (1, 0.0), (2, 0.0)] {
                for row in (0..27).step_by(3) {
                    for x in row..row + 2 {
                        self.lo[a][x] = self.lo[a][x + 1] - shift;
                        self.hi[a][x] = self.hi[a][x + 1] - shift;
                    }
                }
            }
            (2..27).step_by(3)
        } else {
            (0..27).step_by(1)
        };
        for s in slots {
            let (lo, hi) = if around[s].is_empty() {
                ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3])
            } else {
                let (lo, hi) = self.cells.get(local, around[s].clone());
                let o = OFFSETS[s].as_vec3().to_array();
                (
                    std::array::from_fn(|a| lo[a] + o[a]),
                    std::array::from_fn(|a| hi[a] + o[a]),
                )
            };
            for a in 0..3 {
                self.lo[a][s] = lo[a];
                self.hi[a][s] = hi[a];
            }
        }
    }

    /// The mask of the cells whose box is nearer to `f` (home cell units)
    /// than the square root of `prune`.
    #[inline]
    fn near(&self, f: [f32; 3], prune: f32) -> u32 {
        let f = f.map(Vec4::splat);
        let prune = Vec4::splat(prune);
        let mut mask = 0;
        for q in 0..STENCIL_BLOCKS {
            let mut gap = Vec4::ZERO;
            for (a, &f) in f.iter().enumerate() {
                let below = Vec4::from_slice(&self.lo[a][LANES * q..]) - f;
                let above = f - Vec4::from_slice(&self.hi[a][LANES * q..]);
                let d = below.max(above).max(Vec4::ZERO);
                gap += d * d;
            }
            mask |= gap.cmplt(prune).bitmask() << (LANES * q);
        }
        mask
    }
}

/// Lines of a [`CellBoxes`] cache (a power of two).
const BOX_LINES: usize = 512;

/// The box of the particles' cell-local coordinates of each occupied cell
/// one task has met, direct-mapped on the cell's first particle (which
/// names an occupied cell) and computed from [`Local`] on a miss, so that
/// the boxes do not depend on what the cache holds. A cell is in the
/// stencil of up to 27 cells of a task: most lookups are repeats. 14 KiB.
struct CellBoxes {
    lines: Box<[BoxLine; BOX_LINES]>,
}

/// One line of [`CellBoxes`].
#[derive(Clone, Copy)]
struct BoxLine {
    /// The cell's first particle; `u32::MAX` (never the first particle of
    /// an occupied cell, as there are fewer than `2^32` particles) for an
    /// empty line.
    first: u32,
    lo: [f32; 3],
    hi: [f32; 3],
}

impl Default for CellBoxes {
    fn default() -> Self {
        CellBoxes {
            lines: Box::new(
                [BoxLine {
                    first: u32::MAX,
                    lo: [0.0; 3],
                    hi: [0.0; 3],
                }; BOX_LINES],
            ),
        }
    }
}

impl CellBoxes {
    /// The box of the particles `range` (one occupied cell).
    #[inline]
    fn get(&mut self, local: &Local<'_>, range: Range<u32>) -> ([f32; 3], [f32; 3]) {
        debug_assert!(!range.is_empty());
        // Fibonacci hashing: the first particles of nearby cells differ in
        // their low bits by small multiples of the occupancy.
        let line = range.start.wrapping_mul(0x9e37_79b9) >> (32 - BOX_LINES.trailing_zeros());
        let line = &mut self.lines[line as usize];
        if line.first != range.start {
            let r = range.start as usize..range.end as usize;
            let mut lo = [f32::INFINITY; 3];
            let mut hi = [f32::NEG_INFINITY; 3];
            // Comparisons rather than `f32::min`, whose NaN rules cost
            // instructions: coordinates of a blocked pass are finite.
            for (a, axis) in [&local.x, &local.y, &local.z].into_iter().enumerate() {
                for &v in &axis[r.clone()] {
                    lo[a] = if v < lo[a] { v } else { lo[a] };
                    hi[a] = if v > hi[a] { v } else { hi[a] };
                }
            }
            *line = BoxLine {
                first: range.start,
                lo,
                hi,
            };
        }
        (line.lo, line.hi)
    }
}

/// What one rebuild of the lists shares between its tasks.
pub(super) struct Pass<'a, K: CellKey> {
    hash: &'a CellHash<K>,
    positions: &'a [DVec3],
    local: Local<'a>,
    radius_squared: f32,
    /// Squared reach in cell units beyond which a cell is skipped.
    prune: f32,
    /// The band of the quick test: below `sure` accepted, from `unsure` on
    /// rejected, in between decided by [`within`] (squared cell units).
    sure: f32,
    unsure: f32,
    /// Each pair once: only neighbours after the particle (`j > i`).
    once: bool,
}

impl<'a, K: CellKey> Pass<'a, K> {
    /// The pass over `positions` (cell-sorted by `hash`), whose cell-local
    /// coordinates `local` holds.
    pub(super) fn new(
        hash: &'a CellHash<K>,
        positions: &'a [DVec3],
        local: Local<'a>,
        once: bool,
    ) -> Self {
        let geometry = &hash.geometry;
        let radius_squared = (geometry.radius as f32).powi(2);
        let reach = geometry.radius / geometry.cell_side * (1.0 + PRUNE_SLACK);
        let cells_squared = radius_squared as f64 / (geometry.cell_side * geometry.cell_side);
        Pass {
            hash,
            positions,
            local,
            radius_squared,
            prune: (reach * reach) as f32,
            sure: (cells_squared * (1.0 - BAND)) as f32,
            unsure: (cells_squared * (1.0 + BAND)) as f32,
            once,
        }
    }

    /// Writes the lists of particles `range` (one task) into `list`.
    pub(super) fn task<R: LookupRecorder>(
        &self,
        range: Range<usize>,
        list: &mut ChunkLists,
        recorder: &mut R,
    ) {
        with_flat(|out| self.chunk(range, list, out, recorder));
    }

    /// Writes the lists of particles `range` (one task) into `list`, with
    /// `out` as scratch.
    ///
    /// Cell by cell: the 27 ranges around the cell, and the boxes of their
    /// particles, are looked up once; each particle of the cell then tests
    /// the cells whose box its reach meets, in stencil order, a block of
    /// consecutive candidates at a time, and appends the accepted ones with
    /// one store per block.
    fn chunk<R: LookupRecorder>(
        &self,
        range: Range<usize>,
        list: &mut ChunkLists,
        out: &mut Vec<u32>,
        recorder: &mut R,
    ) {
        let keys = &self.hash.keys()[range.clone()];
        list.begin(range.len());
        let mut len = 0usize;
        let mut cache = StencilCache::default();
        let mut boxes = StencilBoxes::default();
        let mut run = 0;
        while run < keys.len() {
            let around = cache.around(self.hash, keys[run], recorder);
            let end = (around[13].end as usize - range.start).min(keys.len());
            boxes.update(&self.local, keys[run], around);
            let room: usize = around
                .iter()
                .filter(|r| !r.is_empty())
                .map(|r| r.len() + LANES)
                .sum();
            let wanted = self.wanted_cells(around);
            for i in range.start + run..range.start + end {
                if out.len() < len + room {
                    out.resize(len + room, 0);
                }
                let cells = self.reachable(i, &boxes) & wanted;
                len = self.append(i, cells, around, out, len);
                list.end(len);
            }
            run = end;
        }
        list.pack(range.start, &out[..len]);
    }

    /// The stencil cells around a cell (ranges `around`) its particles may
    /// list: all, or for each pair once those that start after it (in cell
    /// order the cells that start before hold only earlier particles; the
    /// cell itself is searched from the particle on).
    #[inline]
    fn wanted_cells(&self, around: &[Range<u32>; 27]) -> u32 {
        if !self.once {
            return u32::MAX;
        }
        let own = around[13].start;
        (0..27)
            .filter(|&s| around[s].start >= own)
            .fold(0, |m, s| m | 1 << s)
    }

    /// The mask of stencil cells particle `i` searches: those whose box is
    /// within its reach. (For cells of side `2h` these are some of the 2x2x2
    /// block on its side of the cell centre, see [`CellSize::TwoH`]: every
    /// other cell is at least half a cell away.)
    #[inline]
    fn reachable(&self, i: usize, stencil: &StencilBoxes<K>) -> u32 {
        let local = self.local;
        stencil.near([local.x[i], local.y[i], local.z[i]], self.prune)
    }

    /// Appends to `out[len..]` the neighbours of particle `i` in the stencil
    /// cells of `cells` (ranges `around`), in stencil then particle order,
    /// and returns the new length. `out` must have room for every candidate
    /// plus [`LANES`] per cell.
    #[inline]
    fn append(
        &self,
        i: usize,
        mut cells: u32,
        around: &[Range<u32>; 27],
        out: &mut [u32],
        mut len: usize,
    ) -> usize {
        let local = self.local;
        let ui = [local.x[i], local.y[i], local.z[i]];
        let xi = self.positions[i];
        let i = i as u32;
        while cells != 0 {
            let s = cells.trailing_zeros() as usize;
            cells &= cells - 1;
            let o = OFFSETS[s];
            // The particle relative to the candidate cell's corner.
            let px = Vec4::splat(ui[0] - o.x as f32);
            let py = Vec4::splat(ui[1] - o.y as f32);
            let pz = Vec4::splat(ui[2] - o.z as f32);
            let range = around[s].clone();
            len = if s == 13 && self.once {
                self.cell::<false>(i, xi, [px, py, pz], i + 1..range.end, out, len)
            } else if s == 13 {
                self.cell::<true>(i, xi, [px, py, pz], range, out, len)
            } else {
                self.cell::<false>(i, xi, [px, py, pz], range, out, len)
            };
        }
        len
    }

    /// Appends the neighbours among candidates `range` (one stencil cell)
    /// of particle `i` at `xi`, which is at `p` relative to the cell's
    /// corner; `HOME` when the cell is the particle's own, which holds `i`.
    #[inline(always)]
    fn cell<const HOME: bool>(
        &self,
        i: u32,
        xi: DVec3,
        p: [Vec4; 3],
        range: Range<u32>,
        out: &mut [u32],
        mut len: usize,
    ) -> usize {
        let (sure, unsure) = (Vec4::splat(self.sure), Vec4::splat(self.unsure));
        let local = self.local;
        // Whole blocks: the last may reach into the padding.
        let Range { start, end } = range;
        let blocks = (start as usize)
            ..(start as usize + (end - start).div_ceil(LANES as u32) as usize * LANES);
        let mut j = start;
        for ((bx, by), bz) in local.x[blocks.clone()]
            .chunks_exact(LANES)
            .zip(local.y[blocks.clone()].chunks_exact(LANES))
            .zip(local.z[blocks].chunks_exact(LANES))
        {
            let dx = p[0] - Vec4::from_slice(bx);
            let dy = p[1] - Vec4::from_slice(by);
            let dz = p[2] - Vec4::from_slice(bz);
            // Lane-wise, the same order of operations as `within`.
            let r2 = dx * dx + dy * dy + dz * dz;
            let valid = if end - j < LANES as u32 {
                (1 << (end - j)) - 1
            } else {
                (1 << LANES) - 1
            };
            let mut accepted = r2.cmplt(sure).bitmask() as usize & valid;
            let maybe = r2.cmplt(unsure).bitmask() as usize & valid;
            if maybe != accepted {
                accepted |= self.decide(xi, j, maybe & !accepted);
            }
            if HOME {
                let own = i.wrapping_sub(j);
                if own < LANES as u32 {
                    accepted &= !(1 << own);
                }
            }
            let (lanes, count) = COMPRESS[accepted];
            let dst = &mut out[len..len + LANES];
            for (d, l) in dst.iter_mut().zip(lanes) {
                *d = j + l;
            }
            len += count;
            j += LANES as u32;
        }
        len
    }

    /// The lanes of `lanes` (candidates `j + lane`) that [`within`] accepts.
    #[cold]
    fn decide(&self, xi: DVec3, j: u32, lanes: usize) -> usize {
        (0..LANES)
            .filter(|&l| {
                lanes & (1 << l) != 0
                    && within(xi, self.positions[j as usize + l], self.radius_squared).is_some()
            })
            .fold(0, |m, l| m | 1 << l)
    }
}
