//! Consumes a simulation's cells with their costs and produces each rank's
//! territory in a distributed run: a contiguous range of curve positions
//! of the scene's cells (those of the search radius with the skin), cut
//! where the partition planner cuts the occupied ones. Every point of the
//! domain, occupied or not, so has one owner, which every rank computes
//! alike.

use glam::{DVec3, I64Vec3};
use rayon::prelude::*;

use super::partition::{CellLoad, CellLoads, Curve, clean_cuts, cuts, cuts_to};
use crate::Simulation;
use crate::hash::order::hilbert_index;
use crate::hash::{CellGeometry, CellKey, KeyWidth};
use crate::scene::Scene;

/// The ranks' territories: rank `r` owns the cells (of `geometry`) whose
/// curve position lies in `starts[r]..starts[r + 1]` (the last rank's
/// range is open).
#[derive(Clone, Debug, PartialEq)]
pub struct Territory {
    curve: Curve,
    /// The cells positions fall in: the scene's, for the search radius
    /// with the skin (the largest the run searches with).
    geometry: CellGeometry,
    /// The lowest and highest cell the curve spans (the box of the cells it
    /// was cut for); cells beyond are clamped to them.
    lowest: I64Vec3,
    highest: I64Vec3,
    /// Bits per axis of the Hilbert curve over `lowest..=highest`.
    bits: u32,
    /// `starts[r]`: the first curve position of rank `r`; `starts[0] == 0`,
    /// non-decreasing.
    starts: Vec<u128>,
}

impl Territory {
    /// The territories of `ranks` ranks for `sim` (a simulation of `scene`
    /// holding every particle, its lists current): the occupied cells cut
    /// along `curve` by their costs (particles times neighbours) as
    /// [`super::CurveOrder::cut`] cuts them.
    pub fn plan(scene: &Scene, sim: &Simulation, curve: Curve, ranks: usize) -> Self {
        let geometry = *sim.hash().geometry();
        debug_assert_eq!(
            geometry,
            scene.cell_geometry(),
            "planned on the scene's cells"
        );
        let loads = CellLoads::of(sim);
        let cells: Vec<(I64Vec3, u64)> = loads.cells.iter().map(|l| (l.cell, l.cost)).collect();
        Territory::cut(geometry, curve, &cells, ranks)
    }

    /// The territories of `ranks` ranks for the occupied `cells` (of
    /// `geometry`, distinct) with their costs, cut along `curve` where the
    /// running cost is nearest each rank's share (or at a clean cut near
    /// it). The curve is taken from the corner of the cells' box, as the
    /// partition planner takes it; cells outside the box take the position
    /// of the nearest cell on it. With no cells, rank 0 owns everything.
    pub fn cut(
        geometry: CellGeometry,
        curve: Curve,
        cells: &[(I64Vec3, u64)],
        ranks: usize,
    ) -> Self {
        assert!(ranks >= 1, "at least one rank");
        let mut territory = Territory::framed(geometry, curve, cells);
        let along = territory.along(cells);
        let bounds = cuts(&along.prefix, &along.clean, ranks);
        territory.starts = along.starts(&bounds);
        territory
    }

    /// The same territories' kind (cells and curve) cut anew for `cells`
    /// (as [`Territory::cut`]), but with each boundary moved by at most
    /// `bound` times the mean rank cost from where these territories put
    /// it: the cost below boundary `r` (owned by ranks `0..r` now) goes
    /// towards `r` shares, by no more than the bound.
    pub fn recut(&self, cells: &[(I64Vec3, u64)], bound: f64) -> Self {
        let ranks = self.ranks();
        let mut below = vec![0u128; ranks + 1];
        for &(cell, cost) in cells {
            below[self.owner_of_cell(cell) + 1] += cost as u128;
        }
        for r in 1..=ranks {
            below[r] += below[r - 1];
        }
        let (n, total) = (ranks as u128, below[ranks]);
        let step = (bound * total as f64) as u128;
        let targets: Vec<u128> = (1..ranks)
            .map(|r| {
                (r as u128 * total).clamp((below[r] * n).saturating_sub(step), below[r] * n + step)
            })
            .collect();
        let mut territory = Territory::framed(self.geometry, self.curve, cells);
        let along = territory.along(cells);
        let bounds = cuts_to(&along.prefix, &along.clean, &targets);
        territory.starts = along.starts(&bounds);
        territory
    }

    /// One rank owning everything, along `curve` over the box of `cells`.
    fn framed(geometry: CellGeometry, curve: Curve, cells: &[(I64Vec3, u64)]) -> Self {
        let (lo, hi) = key_range(geometry.key);
        let first = cells.first().map_or(I64Vec3::ZERO, |c| c.0);
        let lowest = cells
            .iter()
            .fold(first, |m, c| m.min(c.0))
            .max(I64Vec3::splat(lo));
        let highest = cells
            .iter()
            .fold(first, |m, c| m.max(c.0))
            .min(I64Vec3::splat(hi));
        let span = (highest - lowest).max_element().max(1) as u64;
        Territory {
            curve,
            geometry,
            lowest,
            highest,
            bits: (u64::BITS - span.leading_zeros()).min(42),
            starts: vec![0],
        }
    }

    /// `cells` in the order of this curve, with their running costs and
    /// clean cuts.
    fn along(&self, cells: &[(I64Vec3, u64)]) -> Along {
        let index: Vec<u128> = cells.par_iter().map(|c| self.position(c.0)).collect();
        let mut order: Vec<u32> = (0..index.len() as u32).collect();
        order.par_sort_unstable_by_key(|&c| index[c as usize]);
        let mut prefix = vec![0u64];
        for &c in &order {
            prefix.push(prefix.last().unwrap() + cells[c as usize].1);
        }
        let loads: Vec<CellLoad> = cells
            .iter()
            .map(|&(cell, cost)| CellLoad {
                cell,
                particles: 0,
                cost,
                octants: [0; 8],
            })
            .collect();
        let clean = clean_cuts(&loads, &order);
        let positions = order.iter().map(|&c| index[c as usize]).collect();
        Along {
            positions,
            prefix,
            clean,
        }
    }

    /// Number of ranks.
    pub fn ranks(&self) -> usize {
        self.starts.len()
    }

    /// The cells territories are made of.
    pub fn geometry(&self) -> &CellGeometry {
        &self.geometry
    }

    /// The position along the curve of `cell` (clamped to the curve's box).
    pub fn position(&self, cell: I64Vec3) -> u128 {
        let c = cell.clamp(self.lowest, self.highest);
        match self.curve {
            Curve::Morton => match self.geometry.key {
                KeyWidth::Narrow => u64::encode_unchecked(c) as u128,
                KeyWidth::Wide => u128::encode_unchecked(c),
            },
            Curve::Hilbert => {
                hilbert_index((c - self.lowest).to_array().map(|v| v as u64), self.bits)
            }
        }
    }

    /// The rank owning `cell` (of [`Territory::geometry`]).
    pub fn owner_of_cell(&self, cell: I64Vec3) -> usize {
        let p = self.position(cell);
        self.starts.partition_point(|&s| s <= p) - 1
    }

    /// The rank owning the point `x`.
    pub fn owner(&self, x: DVec3) -> usize {
        self.owner_of_cell(self.geometry.cell_of(x))
    }

    /// The ranks owning some point of cell `cell` of `search` (cells of
    /// the same anchor, no larger than the territory's), in rank order.
    pub fn owners_of(&self, search: &CellGeometry, cell: I64Vec3, out: &mut Vec<usize>) {
        out.clear();
        let ratio = search.cell_side / self.geometry.cell_side;
        debug_assert!(ratio <= 1.0 + 1e-12 && search.anchor == self.geometry.anchor);
        if ratio == 1.0 {
            out.push(self.owner_of_cell(cell));
            return;
        }
        // The territory cells the search cell overlaps: at most two per
        // axis; rounding can only add one more, never miss one.
        let lo = (cell.as_dvec3() * ratio).floor().as_i64vec3();
        let hi = ((cell + 1).as_dvec3() * ratio).floor().as_i64vec3();
        for z in lo.z..=hi.z {
            for y in lo.y..=hi.y {
                for x in lo.x..=hi.x {
                    out.push(self.owner_of_cell(I64Vec3::new(x, y, z)));
                }
            }
        }
        out.sort_unstable();
        out.dedup();
    }
}

/// Occupied cells in curve order.
struct Along {
    /// Their curve positions, ascending.
    positions: Vec<u128>,
    /// Running costs, from 0 (one more than cells).
    prefix: Vec<u64>,
    /// Whether a cut before each is clean ([`clean_cuts`]).
    clean: Vec<bool>,
}

impl Along {
    /// The first curve position of each rank for cuts `bounds` (indices
    /// into the curve order, as [`cuts`] gives them). A cut between cells at
    /// curve positions `a < b` goes halfway: a drop near either side that
    /// moves keeps to its side longer.
    fn starts(&self, bounds: &[usize]) -> Vec<u128> {
        let ranks = bounds.len() - 1;
        let at = |k: usize| self.positions[k];
        bounds[1..ranks]
            .iter()
            .map(|&b| match b {
                _ if b >= self.positions.len() => u128::MAX,
                0 => 0,
                _ => at(b - 1) + (at(b) - at(b - 1)).div_ceil(2),
            })
            .fold(vec![0], |mut s, p| {
                s.push(p.max(*s.last().unwrap()));
                s
            })
    }
}

/// The cells keys of `width` may name ([`crate::hash::key_cells`]).
pub(super) fn key_range(width: KeyWidth) -> (i64, i64) {
    match width {
        KeyWidth::Narrow => crate::hash::key_cells::<u64>(),
        KeyWidth::Wide => crate::hash::key_cells::<u128>(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_rank_owns_a_piece_of_the_dam_break_and_the_pieces_cover_it() {
        let scene = crate::Scene::built_in("dam_break", &["h=0.05".into()]).unwrap();
        let sim = Simulation::new(&scene);
        for curve in [Curve::Morton, Curve::Hilbert] {
            for ranks in [1, 2, 3, 4] {
                let t = Territory::plan(&scene, &sim, curve, ranks);
                let mut count = vec![0usize; ranks];
                for &x in &sim.particles().position {
                    count[t.owner(x)] += 1;
                }
                let n = sim.particles().len();
                assert_eq!(count.iter().sum::<usize>(), n);
                for (r, &c) in count.iter().enumerate() {
                    assert!(
                        c * ranks * 2 > n,
                        "{curve:?} {ranks}: rank {r} owns {c} of {n}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_recut_moves_each_boundary_by_at_most_its_bound_and_converges() {
        let scene = crate::Scene::built_in("dam_break", &["h=0.05".into()]).unwrap();
        let geometry = scene.cell_geometry();
        let row: Vec<(I64Vec3, u64)> = (0..100).map(|x| (I64Vec3::new(x, 0, 0), 1)).collect();
        let first = |t: &Territory| (0..100).filter(|&x| t.owner_of_cell(row[x].0) == 0).count();
        // Cut for the first 20 cells only: rank 0 owns 10 of the 100.
        let mut t = Territory::cut(geometry, Curve::Morton, &row[..20], 2);
        assert_eq!(first(&t), 10);
        assert_eq!(first(&Territory::cut(geometry, Curve::Morton, &row, 2)), 50);
        // A quarter of the mean (50 cells) is 12.5 cells a recut: 12 whole.
        let mut owned = vec![first(&t)];
        for _ in 0..4 {
            t = t.recut(&row, 0.25);
            owned.push(first(&t));
        }
        assert_eq!(
            owned,
            [10, 22, 34, 46, 50],
            "cells rank 0 owns after each recut"
        );
    }

    #[test]
    fn a_search_cell_belongs_to_the_owners_of_the_territory_cells_it_overlaps() {
        let scene = crate::Scene::built_in("dam_break", &["h=0.05".into()]).unwrap();
        let sim = Simulation::new(&scene);
        let t = Territory::plan(&scene, &sim, Curve::Hilbert, 3);
        let search = scene.cell_geometry_for(scene.support_radius);
        let mut owners = Vec::new();
        for &x in &sim.particles().position {
            t.owners_of(&search, search.cell_of(x), &mut owners);
            assert!(owners.contains(&t.owner(x)), "{x}");
        }
    }
}
