//! Consumes the spatial hash (either key width) and the cell-sorted positions
//! and produces each particle's list of neighbours within the interaction
//! radius, which the density and force stages gather over. The pass is
//! generic over the key ([`CellKey`]); the lists do not depend on it.

use std::ops::Range;

use glam::{DVec3, Vec4};
use rayon::prelude::*;

use crate::hash::stats::{LookupCounts, LookupRecorder, NoCount};
use crate::hash::{
    CellGeometry, CellHash, CellKey, CellSize, KeyWidth, OFFSETS, SpatialHash, floor,
};
use crate::scene::Slip;

/// Particles per parallel task. Tasks are contiguous runs of cell-sorted
/// particles, so consecutive particles of a task mostly share a cell and its
/// stencil lookups.
pub const CHUNK: usize = 512;

/// True when cell `key` is the +x neighbour of cell `previous`: then two
/// thirds of its stencil are the previous one's, one slot nearer along x
/// (half of all steps between consecutive cells in Morton order).
#[inline]
fn next_along_x<K: CellKey>(previous: Option<K>, key: K) -> bool {
    previous.is_some_and(|p| p.offset_unchecked([1, 0, 0]) == key)
}

/// How near (cells) to the middle of a cell of side `2h` a particle
/// searches the stencil cells on both sides of that axis. A neighbour lies
/// less than `0.5 - 3.3e-7` cells away (the `f32` test's slack against
/// [`crate::hash::CELL_MARGIN`]); the scaled coordinates of the two are
/// each off by up to `|s| 2^-52` cells, `2.4e-7` at the wide keys' limit
/// of `2^30` ([`crate::hash::WIDE_CELL_LIMIT`]), which can outgrow that
/// slack. Within this band of the middle the particle's half is not sure,
/// so both sides are searched; the distance test keeps the lists exact.
/// Narrow keys need none: up to `2^20` cells the roundings stay below
/// `2.4e-10` cells.
const HALF_SLACK: f64 = 1e-6;

/// Lines of a [`RecentCells`] cache (a power of two).
const RECENT: usize = 1024;

/// The table's answers for the cells one task has looked up, direct-mapped
/// on the low bits of the Morton key. A task covers a compact run of cells
/// in Morton order, and each cell is in the stencil of up to 27 of them, so
/// most lookups are repeats: served from these 16 KiB (in the core's first
/// cache level) rather than from the table, whose slots are scattered by
/// the hash. A line holds one key; a newer key that maps to it replaces it.
/// Answers are exact (an occupied cell's range, or the empty range for an
/// unoccupied one), so the lists do not depend on what the cache holds.
/// The low key bits are the same in both widths, so wide keys use the
/// cache alike (32 KiB of lines).
#[derive(Clone, Debug)]
struct RecentCells<K: CellKey> {
    /// `(key, start, end)`; `key == K::EMPTY` (never a Morton key) for an
    /// empty line.
    lines: Box<[(K, u32, u32); RECENT]>,
}

impl<K: CellKey> Default for RecentCells<K> {
    fn default() -> Self {
        RecentCells {
            lines: Box::new([(K::EMPTY, 0, 0); RECENT]),
        }
    }
}

impl<K: CellKey> RecentCells<K> {
    /// The range of cell `key`, from the cache or else from the table.
    #[inline]
    fn find(&mut self, hash: &CellHash<K>, key: K) -> Range<u32> {
        debug_assert!(key != K::EMPTY, "no Morton key is all ones");
        let line = &mut self.lines[key.low_u64() as usize & (RECENT - 1)];
        if line.0 != key {
            let range = hash.table().find(key).unwrap_or(0..0);
            *line = (key, range.start, range.end);
        }
        line.1..line.2
    }
}

/// Looks up the 27 cells around a particle's cell once and serves them to
/// every following particle of the same cell.
#[derive(Clone, Debug)]
pub struct StencilCache<K: CellKey = u64> {
    key: Option<K>,
    around: [Range<u32>; 27],
    selected: [Range<u32>; 27],
    selected_len: usize,
    recent: RecentCells<K>,
}

impl<K: CellKey> Default for StencilCache<K> {
    fn default() -> Self {
        StencilCache {
            key: None,
            around: std::array::from_fn(|_| 0..0),
            selected: std::array::from_fn(|_| 0..0),
            selected_len: 0,
            recent: RecentCells::default(),
        }
    }
}

impl<K: CellKey> StencilCache<K> {
    /// The candidate ranges of the particle at `x` with cell key `key`, in
    /// the fixed stencil order (some may be empty).
    #[inline]
    pub fn candidates(&mut self, hash: &CellHash<K>, key: K, x: DVec3) -> &[Range<u32>] {
        self.candidates_recording(hash, key, x, &mut NoCount)
    }

    /// Like [`StencilCache::candidates`], and reports each table lookup it
    /// makes (27 per new cell) to `recorder`.
    #[inline]
    pub fn candidates_recording<R: LookupRecorder>(
        &mut self,
        hash: &CellHash<K>,
        key: K,
        x: DVec3,
        recorder: &mut R,
    ) -> &[Range<u32>] {
        let geometry = &hash.geometry;
        self.around(hash, key, recorder);
        if geometry.cell_size == CellSize::H {
            &self.around
        } else {
            self.select(searched_offsets(geometry, x));
            &self.selected[..self.selected_len]
        }
    }

    /// The particle ranges of the 27 cells around cell `key`, in the fixed
    /// stencil order (empty for unoccupied cells), looked up only when `key`
    /// differs from the last call's.
    #[inline]
    fn around<R: LookupRecorder>(
        &mut self,
        hash: &CellHash<K>,
        key: K,
        recorder: &mut R,
    ) -> &[Range<u32>; 27] {
        if self.key == Some(key) {
            return &self.around;
        }
        let previous = self.key.replace(key);
        // Keys of particles are at least one cell inside the Morton range
        // (`CellGeometry::key_of`), so every offset has a key.
        if !R::COUNTS && next_along_x(previous, key) {
            // The next cell along x (half of all steps in Morton order):
            // two thirds of the stencil are the last one's, moved by one.
            for row in self.around.chunks_exact_mut(3) {
                row[0] = row[1].clone();
                row[1] = row[2].clone();
            }
            for s in (2..27).step_by(3) {
                let o = OFFSETS[s];
                let neighbour = key.offset_unchecked([1, o.y as i8, o.z as i8]);
                self.around[s] = self.recent.find(hash, neighbour);
            }
        } else {
            for (range, offset) in self.around.iter_mut().zip(OFFSETS) {
                let o = [offset.x as i8, offset.y as i8, offset.z as i8];
                let neighbour = key.offset_unchecked(o);
                *range = if !R::COUNTS {
                    self.recent.find(hash, neighbour)
                } else {
                    let (found, probes) = hash.table().find_counting(neighbour);
                    recorder.record(found.is_some(), probes);
                    found.unwrap_or(0..0)
                };
            }
        }
        &self.around
    }

    fn select(&mut self, wanted: u32) {
        self.selected_len = 0;
        for (s, range) in self.around.iter().enumerate() {
            if !range.is_empty() && wanted >> s & 1 == 1 {
                self.selected[self.selected_len] = range.clone();
                self.selected_len += 1;
            }
        }
    }
}

/// The stencil cells a particle at `x` searches, as bit `s` for offset
/// [`OFFSETS`]`[s]`: all 27 with cells of side `h`; with cells of side
/// `2h`, on each axis the upper half of a cell searches offsets 0 and +1
/// and the lower half -1 and 0 (see `CellSize::TwoH`), and with wide keys,
/// within `HALF_SLACK` of the middle, all three.
#[inline]
pub fn searched_offsets(geometry: &CellGeometry, x: DVec3) -> u32 {
    if geometry.cell_size == CellSize::H {
        return (1 << 27) - 1;
    }
    let slack = match geometry.key {
        KeyWidth::Narrow => 0.0,
        KeyWidth::Wide => HALF_SLACK,
    };
    let s = geometry.scaled(x);
    let f = s - s.floor();
    let upper = f.cmpge(DVec3::splat(0.5 - slack)).bitmask();
    let lower = f.cmplt(DVec3::splat(0.5 + slack)).bitmask();
    SIDES[(upper | lower << 3) as usize]
}

/// [`searched_offsets`] by the halves searched: entry `upper | lower << 3`
/// (bit `a` of each set when the particle searches that side of axis `a`).
const SIDES: [u32; 64] = {
    let mut table = [0u32; 64];
    let mut sides = 0;
    while sides < 64 {
        let mut s = 0;
        while s < 27 {
            let o = OFFSETS[s];
            let (mut a, mut on_side) = (0, true);
            while a < 3 {
                let d = [o.x, o.y, o.z][a];
                on_side &= match d {
                    1 => sides >> a & 1 == 1,
                    -1 => sides >> (a + 3) & 1 == 1,
                    _ => true,
                };
                a += 1;
            }
            table[sides] |= (on_side as u32) << s;
            s += 1;
        }
        sides += 1;
    }
    table
};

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

/// How far (m) each particle may move from where it was when lists of
/// radius `h (1 + skin)` were searched, with every pair now closer than `h`
/// still in them: half the skin (two particles that moved less than that
/// each were closer than `h + skin h`), less `1e-5 h`, far more than the
/// `f32` rounding of the distance tests (below `1e-6` of `h`). At most 0:
/// the lists must be searched after any move.
pub fn skin_travel(h: f64, skin: f64) -> f64 {
    (0.5 * skin - 1e-5).max(0.0) * h
}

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
/// one candidate at a time ([`exact_chunk`]). Both give the same lists.
const MIN_OCCUPANCY: usize = 4;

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
/// block may start at any particle): `scaled(x) - floor(scaled(x))`.
#[derive(Clone, Debug, Default)]
struct Local {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
}

impl Local {
    fn fill(&mut self, geometry: &CellGeometry, positions: &[DVec3]) {
        let geometry = *geometry;
        let n = positions.len();
        for axis in [&mut self.x, &mut self.y, &mut self.z] {
            axis.clear();
            axis.resize(n + LANES - 1, f32::INFINITY);
        }
        let (x, y, z) = (&mut self.x[..n], &mut self.y[..n], &mut self.z[..n]);
        x.par_chunks_mut(CHUNK)
            .zip(y.par_chunks_mut(CHUNK))
            .zip(z.par_chunks_mut(CHUNK))
            .zip(positions.par_chunks(CHUNK))
            .for_each(|(((x, y), z), p)| {
                for (((x, y), z), p) in x.iter_mut().zip(y).zip(z).zip(p) {
                    let s = geometry.scaled(*p);
                    *x = (s.x - floor(s.x)) as f32;
                    *y = (s.y - floor(s.y)) as f32;
                    *z = (s.z - floor(s.z)) as f32;
                }
            });
    }

    fn allocated_bytes(&self) -> usize {
        (self.x.capacity() + self.y.capacity() + self.z.capacity()) * size_of::<f32>()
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
    fn update(&mut self, local: &Local, key: K, around: &[Range<u32>; 27]) {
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
    fn get(&mut self, local: &Local, range: Range<u32>) -> ([f32; 3], [f32; 3]) {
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
struct Pass<'a, K: CellKey> {
    hash: &'a CellHash<K>,
    positions: &'a [DVec3],
    local: &'a Local,
    radius_squared: f32,
    /// Squared reach in cell units beyond which a cell is skipped.
    prune: f32,
    /// The band of the quick test: below `sure` accepted, from `unsure` on
    /// rejected, in between decided by [`within`] (squared cell units).
    sure: f32,
    unsure: f32,
}

thread_local! {
    /// Each worker's lists of the task at hand, before they are copied out
    /// at their exact length; kept between rebuilds.
    static SCRATCH: std::cell::RefCell<Vec<u32>> = const { std::cell::RefCell::new(Vec::new()) };
}

impl<'a, K: CellKey> Pass<'a, K> {
    fn new(hash: &'a CellHash<K>, positions: &'a [DVec3], local: &'a Local) -> Self {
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
        }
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
        list.offsets.clear();
        list.offsets.reserve_exact(range.len() + 1);
        list.offsets.push(0);
        let mut len = 0usize;
        let mut cache = StencilCache::default();
        let mut boxes = StencilBoxes::default();
        let mut run = 0;
        while run < keys.len() {
            let around = cache.around(self.hash, keys[run], recorder);
            let end = (around[13].end as usize - range.start).min(keys.len());
            boxes.update(self.local, keys[run], around);
            let room: usize = around
                .iter()
                .filter(|r| !r.is_empty())
                .map(|r| r.len() + LANES)
                .sum();
            for i in range.start + run..range.start + end {
                if out.len() < len + room {
                    out.resize(len + room, 0);
                }
                let cells = self.reachable(i, &boxes);
                len = self.append(i, cells, around, out, len);
                list.offsets.push(len as u32);
            }
            run = end;
        }
        copy_exact(&out[..len], &mut list.indices);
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
            len = if s == 13 {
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
    /// Scratch of the pass, kept between rebuilds.
    local: Local,
}

/// The lists of particles `range` by the plain search: every candidate of
/// the stencil through [`within`], one at a time, pushed straight into the
/// task's buffer (which keeps its capacity between steps). Used when cells
/// hold fewer than [`MIN_OCCUPANCY`] particles on average (blocks would be
/// mostly padding), and when some key was clamped (only non-finite or
/// escaped positions), where cell-local coordinates and the reach of a
/// cell's box mean nothing.
fn exact_chunk<K: CellKey, R: LookupRecorder>(
    hash: &CellHash<K>,
    positions: &[DVec3],
    range: Range<usize>,
    list: &mut ChunkLists,
    recorder: &mut R,
) {
    let r2 = (hash.geometry.radius as f32).powi(2);
    list.offsets.clear();
    list.offsets.reserve_exact(range.len() + 1);
    list.offsets.push(0);
    list.indices.clear();
    let mut cache = StencilCache::default();
    for i in range {
        let xi = positions[i];
        for r in cache.candidates_recording(hash, hash.keys()[i], xi, recorder) {
            for j in r.clone() {
                if j as usize != i && within(xi, positions[j as usize], r2).is_some() {
                    list.indices.push(j);
                }
            }
        }
        list.offsets.push(list.indices.len() as u32);
    }
}

/// Copies `from` into `to`, which gets exactly its length when it must
/// grow (a fresh buffer: growing the old one would copy its stale
/// contents).
fn copy_exact(from: &[u32], to: &mut Vec<u32>) {
    if to.capacity() < from.len() {
        *to = Vec::with_capacity(from.len());
    }
    to.clear();
    to.extend_from_slice(from);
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
        match hash {
            SpatialHash::Narrow(h) => self.rebuild_keyed(h, positions),
            SpatialHash::Wide(h) => self.rebuild_keyed(h, positions),
        }
    }

    /// [`NeighborLists::rebuild_recording`] for keys `K`.
    fn rebuild_keyed<K: CellKey, R: LookupRecorder + Default + Send>(
        &mut self,
        hash: &CellHash<K>,
        positions: &[DVec3],
    ) -> R {
        let n = positions.len();
        assert_eq!(hash.keys().len(), n, "hash built for other particles");
        self.chunks
            .resize_with(n.div_ceil(CHUNK), ChunkLists::default);
        self.len = n;
        // Blocks of LANES candidates pay off when cells hold several
        // particles; in sparse ones most lanes would be padding.
        let dense = hash.cells().len() * MIN_OCCUPANCY <= n;
        let blocked = hash.keys_are_cells() && dense;
        if blocked {
            self.local.fill(&hash.geometry, positions);
        }
        let pass = blocked.then(|| Pass::new(hash, positions, &self.local));
        let recorders: Vec<R> =
            self.chunks
                .par_iter_mut()
                .enumerate()
                .map(|(c, list)| {
                    let mut recorder = R::default();
                    let range = c * CHUNK..((c + 1) * CHUNK).min(n);
                    match &pass {
                        Some(pass) => SCRATCH
                            .with_borrow_mut(|out| pass.chunk(range, list, out, &mut recorder)),
                        None => exact_chunk(hash, positions, range, list, &mut recorder),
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
            + self.local.allocated_bytes()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::I64Vec3;

    #[test]
    fn a_particle_searches_the_block_on_its_side_of_each_axis() {
        let g = CellGeometry::new(DVec3::ZERO, 1.0, CellSize::TwoH);
        let side = g.cell_side;
        // Upper half in x, lower in y and z: offsets x in {0, 1}, y and z in {-1, 0}.
        let x = DVec3::new(0.75, 0.25, 0.1) * side;
        let wanted = searched_offsets(&g, x);
        for (s, o) in OFFSETS.iter().enumerate() {
            let expected = o.x >= 0 && o.y <= 0 && o.z <= 0;
            assert_eq!(wanted >> s & 1 == 1, expected, "{o}");
        }
        assert_eq!(wanted.count_ones(), 8);
        let all = CellGeometry::new(DVec3::ZERO, 1.0, CellSize::H);
        assert_eq!(searched_offsets(&all, x), (1 << 27) - 1);
        // With wide keys, a particle at a cell's middle searches both sides.
        let wide = g.with_key(KeyWidth::Wide);
        let middle = DVec3::new(0.5, 0.25, 0.25) * side;
        assert_eq!(searched_offsets(&wide, middle).count_ones(), 12);
    }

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
