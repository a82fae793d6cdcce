//! Consumes particle positions and produces the spatial hash: every particle's
//! cell key, the particles sorted by key, and a table from each occupied cell
//! to its contiguous particle range.
//!
//! Only occupied cells exist anywhere in this module: memory follows the
//! particle count, never the volume of the domain.

pub mod morton;
pub mod order;
pub mod profile;
pub mod sort;
pub mod stats;
pub mod table;

use glam::{DVec3, I64Vec3};
use rayon::prelude::*;

use crate::particles::{Particles, Scratch};
pub use morton::{CellKey, KeyWidth};
use sort::KeySorter;
use table::{CellTable, TableConfig};

/// Cells of a wide-keyed domain lie in `[-WIDE_CELL_LIMIT, WIDE_CELL_LIMIT]`
/// per axis around its centre (`2^31 + 1` cells): not the key's range (42
/// bits) but the `f64` one. A scaled coordinate of magnitude up to `2^30`
/// is off by at most `2^30 2^-52 = 2.4e-7` cells, so the difference of two
/// is off by under `4.8e-7`, less than the `6.5e-7` by which
/// [`CELL_MARGIN`] keeps two accepted particles' scaled distance below one
/// cell: the stencil still holds every neighbour. Beyond it the roundings
/// would outgrow the margin.
pub const WIDE_CELL_LIMIT: i64 = 1 << 30;

/// Cells per axis a wide-keyed domain may span: `2 WIDE_CELL_LIMIT + 1`.
pub const WIDE_MAX_CELLS: i64 = 2 * WIDE_CELL_LIMIT + 1;

/// The cells a particle's key may name for keys `K`: the key's range less
/// its outermost ring (so that every such cell's 27 neighbours have keys),
/// and for wide keys the `f64` range [`WIDE_CELL_LIMIT`] plus one ring.
/// Scenes are checked at load to lie in it without the extra ring
/// ([`CellGeometry::check_box`]); positions outside are clamped.
#[inline]
pub fn key_cells<K: CellKey>() -> (i64, i64) {
    match K::WIDTH {
        KeyWidth::Narrow => (K::MIN_CELL + 1, K::MAX_CELL - 1),
        KeyWidth::Wide => (-WIDE_CELL_LIMIT - 1, WIDE_CELL_LIMIT + 1),
    }
}

/// Cell sides are the interaction radius times `1 + CELL_MARGIN`. The
/// margin (about 1e-6) exceeds every rounding in the cell coordinate (`f64`,
/// about 1e-16 relative) and in the `f32` distance test (about 1e-7
/// relative), so two particles that the distance test accepts are never two
/// cells apart.
pub const CELL_MARGIN: f64 = 1.0 / (1u64 << 20) as f64;

/// The 27 cell offsets in the fixed order `z`, then `y`, then `x` from -1 to
/// 1; this order (with particle order inside a cell) fixes the order of
/// every sum, which keeps results independent of the thread count.
pub const OFFSETS: [I64Vec3; 27] = {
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

/// `v.floor()` without the library call that `f64::floor` is on the
/// baseline x86-64 target (no SSE4.1 rounding): truncation corrected by one
/// where `|v| < 2^52` (there both are exact), `f64::floor` elsewhere
/// (non-finite values included), so the result is always `v.floor()`.
#[inline(always)]
pub(crate) fn floor(v: f64) -> f64 {
    if v.abs() < (1u64 << 52) as f64 {
        let t = v as i64 as f64;
        if t > v { t - 1.0 } else { t }
    } else {
        v.floor()
    }
}

/// Particles per parallel task of the key computation.
const SORT_CHUNK: usize = 1 << 14;

/// Which cells a particle's neighbours are searched in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
pub enum CellSize {
    /// Cells of side `h`; neighbours lie in the 27 cells around a particle's.
    #[serde(rename = "h")]
    H,
    /// Cells of side `2h`; neighbours lie in the 8 cells of the 2x2x2 block
    /// on the side of the cell's centre where the particle is. The default:
    /// a cell holds about 8 times as many particles as one of side `h`, so
    /// its lookups serve 8 times as many, and the blocked distance tests
    /// fill their lanes; faster on every shipped scene (docs/performance.md).
    #[default]
    #[serde(rename = "2h")]
    TwoH,
}

impl CellSize {
    /// Cell side over interaction radius.
    pub fn factor(self) -> f64 {
        match self {
            CellSize::H => 1.0,
            CellSize::TwoH => 2.0,
        }
    }
}

/// Where the cells are, how big they are and how wide their keys are.
///
/// A position `x` lies in cell `floor((x - anchor) / cell_side)`. The anchor
/// is the centre of the domain, so a domain of up to `2^21 - 2` cells per
/// axis fits the narrow (`u64`) Morton range wherever it sits in space, and
/// one of up to [`WIDE_MAX_CELLS`] the wide (`u128`) one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CellGeometry {
    /// The point where cell `(0, 0, 0)` begins (m).
    pub anchor: DVec3,
    /// Interaction radius `h` (m).
    pub radius: f64,
    /// Side of a cell (m): `radius * factor * (1 + CELL_MARGIN)`.
    pub cell_side: f64,
    /// Which stencil the cells serve.
    pub cell_size: CellSize,
    /// The width of the cell keys, chosen at load (the scene's domain).
    pub key: KeyWidth,
    inverse_side: f64,
}

impl CellGeometry {
    /// Cells for interaction radius `radius`, anchored at `anchor`, with
    /// narrow keys (see [`CellGeometry::with_key`]).
    pub fn new(anchor: DVec3, radius: f64, cell_size: CellSize) -> Self {
        let cell_side = radius * cell_size.factor() * (1.0 + CELL_MARGIN);
        CellGeometry {
            anchor,
            radius,
            cell_side,
            cell_size,
            key: KeyWidth::Narrow,
            inverse_side: 1.0 / cell_side,
        }
    }

    /// The same cells with keys of width `key`.
    pub fn with_key(self, key: KeyWidth) -> Self {
        CellGeometry { key, ..self }
    }

    /// Position in cell units relative to the anchor.
    #[inline]
    pub fn scaled(&self, x: DVec3) -> DVec3 {
        (x - self.anchor) * self.inverse_side
    }

    /// The integer cell of `x`, not clamped: may lie outside the Morton range.
    #[inline]
    pub fn cell_of(&self, x: DVec3) -> I64Vec3 {
        self.scaled(x).map(floor).as_i64vec3()
    }

    /// The Morton key `K` of the cell of `x`. Cells outside
    /// [`key_cells`] (only non-finite or escaped positions: scenes are
    /// checked at load) are clamped to its border, so that every cell's 27
    /// neighbours have keys and no position aliases a distant cell.
    #[inline]
    pub fn key_of<K: CellKey>(&self, x: DVec3) -> K {
        let (lo, hi) = key_cells::<K>();
        let c = self
            .cell_of(x)
            .clamp(I64Vec3::splat(lo), I64Vec3::splat(hi));
        K::encode_unchecked(c)
    }

    /// The cells per axis around the anchor that a domain may reach with
    /// keys of this geometry's width: `(lowest, highest)`, so that one more
    /// ring still has keys (and, for wide keys, the `f64` precision holds:
    /// [`WIDE_CELL_LIMIT`]).
    pub fn domain_cells(&self) -> (i64, i64) {
        match self.key {
            KeyWidth::Narrow => (morton::MIN_CELL + 1, morton::MAX_CELL - 1),
            KeyWidth::Wide => (-WIDE_CELL_LIMIT, WIDE_CELL_LIMIT),
        }
    }

    /// Checks that the box `[min, max]` lies in [`CellGeometry::domain_cells`];
    /// on failure returns the axis (0..3), the offending coordinate and its
    /// cell.
    pub fn check_box(&self, min: DVec3, max: DVec3) -> Result<(), (usize, f64, i64)> {
        let (lo, hi) = self.domain_cells();
        for corner in [min, max] {
            let c = self.cell_of(corner);
            for axis in 0..3 {
                if c[axis] < lo || c[axis] > hi {
                    return Err((axis, corner[axis], c[axis]));
                }
            }
        }
        Ok(())
    }
}

/// Stage 2 for any sorted `keys`: the runs of equal keys become the
/// occupied cells (`cells[c]` holds items `starts[c]..starts[c + 1]`) and
/// their entries in `table`. Shared by the fluid's hash and the solids'
/// boundary samples.
pub fn table_runs<K: CellKey>(
    keys: &[K],
    cells: &mut Vec<K>,
    starts: &mut Vec<u32>,
    table: &mut CellTable<K>,
) {
    cells.clear();
    starts.clear();
    for (i, &k) in keys.iter().enumerate() {
        if cells.last() != Some(&k) {
            cells.push(k);
            starts.push(i as u32);
        }
    }
    starts.push(keys.len() as u32);
    let entries = cells
        .iter()
        .zip(starts.windows(2))
        .map(|(&k, w)| (k, w[0], w[1]));
    table.rebuild(cells.len(), entries);
}

/// The spatial hash of one set of positions, with cell keys `K`.
///
/// After [`CellHash::sort`] and [`CellHash::build`]:
/// `keys[i]` is the cell key of particle `i`, `keys` is sorted, and cell `c`
/// (in Morton order) has key `cells[c]` and particles
/// `starts[c]..starts[c + 1]`; `table.find(cells[c])` returns that range.
#[derive(Clone, Debug)]
pub struct CellHash<K: CellKey> {
    /// Cell placement and size; `geometry.key` is `K::WIDTH`.
    pub geometry: CellGeometry,
    keys: Vec<K>,
    cells: Vec<K>,
    starts: Vec<u32>,
    table: CellTable<K>,
    sorter: KeySorter<K>,
    order: Vec<u32>,
    /// What [`CellHash::sort`] permutes through.
    scratch: Scratch,
    /// Indices whose key changed at the last sort (scratch).
    moved: Vec<u32>,
    /// Whether every particle's position was finite and its cell
    /// (`CellGeometry::cell_of`) inside the clamp range of
    /// `CellGeometry::key_of` at the last sort, so that each key is the
    /// cell that really holds its particle.
    unclamped: bool,
}

impl<K: CellKey> CellHash<K> {
    /// An empty hash with the given cells (their key width set to `K`'s)
    /// and table configuration.
    pub fn new(geometry: CellGeometry, config: TableConfig) -> Self {
        CellHash {
            geometry: geometry.with_key(K::WIDTH),
            keys: Vec::new(),
            cells: Vec::new(),
            starts: vec![0],
            table: CellTable::new(config),
            sorter: KeySorter::default(),
            order: Vec::new(),
            scratch: Scratch::default(),
            unclamped: true,
            moved: Vec::new(),
        }
    }

    /// Stage 1: computes every particle's cell key and reorders the
    /// particles (all fields, through [`Particles::permute`]) into key order.
    /// Returns whether the order changed.
    ///
    /// When the particles are as many as at the last sort, only those whose
    /// key changed are sorted and merged into the rest
    /// ([`KeySorter::sort_moved`]), unless more than a quarter changed or
    /// the rest is out of order (then the full radix sort runs). Both give
    /// the same order: by key, and in a cell by id ([`KeySorter::sort`]).
    pub fn sort(&mut self, particles: &mut Particles) -> bool {
        let mut scratch = std::mem::take(&mut self.scratch);
        let changed = self.sort_through(particles, &mut scratch);
        self.scratch = scratch;
        changed
    }

    /// [`CellHash::sort`], permuting through `scratch` (which a caller may
    /// share with the neighbour search) instead of the hash's own.
    pub fn sort_through(&mut self, particles: &mut Particles, scratch: &mut Scratch) -> bool {
        let geometry = self.geometry;
        let n = particles.len();
        // The keys of the last sort, when they were for as many particles,
        // mostly still hold (particles rarely change cell in a step).
        let previous = self.keys.len() == n;
        self.keys.resize(n, K::ZERO);
        let (lo, hi) = key_cells::<K>();
        let parts: Vec<(bool, Vec<u32>)> = self
            .keys
            .par_chunks_mut(SORT_CHUNK)
            .zip(particles.position.par_chunks(SORT_CHUNK))
            .enumerate()
            .map(|(c, (keys, positions))| {
                let mut inside = true;
                let mut moved = Vec::new();
                for (i, (k, &x)) in keys.iter_mut().zip(positions).enumerate() {
                    // `CellGeometry::key_of`, with the cell computed once
                    // for the key and for the range check.
                    let cell = geometry.cell_of(x);
                    let clamped = cell.clamp(I64Vec3::splat(lo), I64Vec3::splat(hi));
                    inside &= x.is_finite() && clamped == cell;
                    let key = K::encode_unchecked(clamped);
                    debug_assert_eq!(key, geometry.key_of::<K>(x));
                    if previous && key != *k {
                        moved.push((c * SORT_CHUNK + i) as u32);
                    }
                    *k = key;
                }
                (inside, moved)
            })
            .collect();
        self.unclamped = parts.iter().all(|p| p.0);
        let count: usize = parts.iter().map(|p| p.1.len()).sum();
        let mut changed = None;
        if previous && count <= n / 4 {
            let mut moved = std::mem::take(&mut self.moved);
            moved.clear();
            moved.reserve_exact(count);
            for (_, part) in &parts {
                moved.extend_from_slice(part);
            }
            changed =
                self.sorter
                    .sort_moved(&mut self.keys, &particles.id, &moved, &mut self.order);
            self.moved = moved;
        }
        let changed = changed.unwrap_or_else(|| {
            self.sorter
                .sort(&mut self.keys, &particles.id, &mut self.order)
        });
        if changed {
            particles.permute(&self.order, scratch);
        }
        changed
    }

    /// Stage 2: finds the runs of equal keys and stores each occupied cell
    /// in the table. Requires [`CellHash::sort`] on the same positions.
    pub fn build(&mut self) {
        debug_assert!(self.keys.is_sorted(), "build needs sorted keys");
        table_runs(
            &self.keys,
            &mut self.cells,
            &mut self.starts,
            &mut self.table,
        );
    }

    /// Moves the hash to other cells (another search radius or cell
    /// size) of the same key width. The next [`CellHash::sort`] computes
    /// every key afresh and sorts them all.
    pub fn set_geometry(&mut self, geometry: CellGeometry) {
        debug_assert_eq!(geometry.key, K::WIDTH);
        if geometry != self.geometry {
            self.geometry = geometry;
            self.keys.clear();
        }
    }

    /// Cell key of every particle, in particle order (sorted).
    pub fn keys(&self) -> &[K] {
        &self.keys
    }

    /// True when, at the last [`CellHash::sort`], every position was
    /// finite and lay in the cell its key names (no key was clamped to the
    /// outermost ring: only escaped positions are). Then each cell's
    /// particles lie in that cell's box up to rounding, which lets the
    /// neighbour pass skip cells whose box is out of reach.
    pub fn keys_are_cells(&self) -> bool {
        self.unclamped
    }

    /// Keys of the occupied cells, in Morton order.
    pub fn cells(&self) -> &[K] {
        &self.cells
    }

    /// `starts[c]..starts[c + 1]` are the particles of cell `c`.
    pub fn starts(&self) -> &[u32] {
        &self.starts
    }

    /// The table of occupied cells.
    pub fn table(&self) -> &CellTable<K> {
        &self.table
    }

    /// Bytes held by the hash and its buffers.
    pub fn allocated_bytes(&self) -> usize {
        self.structure_bytes() + self.scratch.allocated_bytes()
    }

    /// Bytes of the search structure alone: keys, cells, the permutation,
    /// the table and the sort's buffers, without the buffers that
    /// [`Particles::permute`] moves the particles' fields through.
    pub fn structure_bytes(&self) -> usize {
        (self.keys.capacity() + self.cells.capacity()) * size_of::<K>()
            + (self.starts.capacity() + self.order.capacity()) * size_of::<u32>()
            + self.table.allocated_bytes()
            + self.sorter.allocated_bytes()
            + self.moved.capacity() * size_of::<u32>()
    }
}

/// The spatial hash of a simulation: a [`CellHash`] with the key width its
/// geometry names ([`CellGeometry::key`], chosen at load). Each stage call
/// dispatches once on the width; everything below it is generic over the
/// key, and the neighbour lists it gives are the same for both widths.
#[derive(Clone, Debug)]
pub enum SpatialHash {
    /// `u64` keys, 21 bits per axis.
    Narrow(CellHash<u64>),
    /// `u128` keys, 42 bits per axis.
    Wide(CellHash<u128>),
}

/// Calls `$body` with `$h` bound to the inner [`CellHash`] of `$hash`.
macro_rules! each_width {
    ($hash:expr, $h:ident => $body:expr) => {
        match $hash {
            SpatialHash::Narrow($h) => $body,
            SpatialHash::Wide($h) => $body,
        }
    };
}
pub(crate) use each_width;

impl SpatialHash {
    /// An empty hash with the given cells (and key width) and table
    /// configuration.
    pub fn new(geometry: CellGeometry, config: TableConfig) -> Self {
        match geometry.key {
            KeyWidth::Narrow => SpatialHash::Narrow(CellHash::new(geometry, config)),
            KeyWidth::Wide => SpatialHash::Wide(CellHash::new(geometry, config)),
        }
    }

    /// Stage 1 ([`CellHash::sort`]); returns whether the order changed.
    pub fn sort(&mut self, particles: &mut Particles) -> bool {
        each_width!(self, h => h.sort(particles))
    }

    /// Stage 1 through `scratch` ([`CellHash::sort_through`]).
    pub fn sort_through(&mut self, particles: &mut Particles, scratch: &mut Scratch) -> bool {
        each_width!(self, h => h.sort_through(particles, scratch))
    }

    /// Stage 2 ([`CellHash::build`]).
    pub fn build(&mut self) {
        each_width!(self, h => h.build())
    }

    /// Moves the hash to other cells ([`CellHash::set_geometry`]); a
    /// geometry of the other key width starts an empty hash of that width
    /// with the same table configuration.
    pub fn set_geometry(&mut self, geometry: CellGeometry) {
        if geometry.key != self.geometry().key {
            *self = SpatialHash::new(geometry, self.config());
        }
        each_width!(self, h => h.set_geometry(geometry))
    }

    /// Cell placement, size and key width.
    pub fn geometry(&self) -> &CellGeometry {
        each_width!(self, h => &h.geometry)
    }

    /// The table's configuration.
    pub fn config(&self) -> TableConfig {
        each_width!(self, h => h.table().config())
    }

    /// See [`CellHash::keys_are_cells`].
    pub fn keys_are_cells(&self) -> bool {
        each_width!(self, h => h.keys_are_cells())
    }

    /// Number of occupied cells.
    pub fn cell_count(&self) -> usize {
        each_width!(self, h => h.cells().len())
    }

    /// Slots of the cell table.
    pub fn table_capacity(&self) -> usize {
        each_width!(self, h => h.table().capacity())
    }

    /// The occupied cells' integer coordinates, in Morton order.
    pub fn occupied_cells(&self) -> Vec<I64Vec3> {
        each_width!(self, h => h.cells().iter().map(|k| k.decode()).collect())
    }

    /// `starts[c]..starts[c + 1]` are the particles of cell `c`.
    pub fn starts(&self) -> &[u32] {
        each_width!(self, h => h.starts())
    }

    /// Bytes held by the hash and its buffers.
    pub fn allocated_bytes(&self) -> usize {
        each_width!(self, h => h.allocated_bytes())
    }

    /// See [`CellHash::structure_bytes`].
    pub fn structure_bytes(&self) -> usize {
        each_width!(self, h => h.structure_bytes())
    }
}
