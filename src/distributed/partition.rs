//! Consumes a simulation's occupied cells (their coordinates, particles and
//! neighbour lists) and produces the partition of them among ranks: each
//! rank a contiguous range of the cells along a space-filling curve, cut so
//! that the ranks' costs (particles times neighbours) are as equal as whole
//! cells allow, and for each rank the halo it must receive, its peers and
//! its load.

use glam::{DVec3, I64Vec3};
use hashbrown::HashMap;
use rayon::prelude::*;
use serde::Serialize;

use crate::Simulation;
use crate::hash::order::hilbert_index;
use crate::hash::{CellGeometry, CellSize, OFFSETS};

/// The curve whose order the ranks' ranges follow.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Curve {
    /// Z-order: the order of the hash's sorted cells (Morton keys).
    Morton,
    /// The Hilbert curve ([`hilbert_index`]): consecutive cells share a
    /// face, so a range of it is a more compact piece of space.
    Hilbert,
}

/// Bytes a halo particle carries per step: its position (24), velocity
/// (12) and id (4) before the density stage, then its density (4) before
/// the forces: what the density and force stages of both models read of a
/// neighbour.
pub const HALO_BYTES_PER_PARTICLE: u64 = 24 + 12 + 4 + 4;

/// One occupied cell and the work it holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CellLoad {
    /// Cell coordinates.
    pub cell: I64Vec3,
    /// Particles in it.
    pub particles: u32,
    /// Pair terms its particles evaluate per stage: for each particle, its
    /// neighbours plus itself.
    pub cost: u64,
    /// Its particles by the part of the stencil they search: with cells of
    /// side `2h`, octant `o` (bit `a` set for the upper half along axis
    /// `a`) searches the 2x2x2 block of cells on its side; with cells of
    /// side `h`, every particle is in octant 0 and searches all 27.
    pub octants: [u32; 8],
}

/// The octant of [`CellLoad::octants`] of a particle at `x`.
fn octant(geometry: &CellGeometry, x: DVec3) -> usize {
    if geometry.cell_size != CellSize::TwoH {
        return 0;
    }
    let s = geometry.scaled(x);
    (s - s.floor()).cmpge(DVec3::splat(0.5)).bitmask() as usize
}

/// A simulation's occupied cells with their loads, and the stencil they
/// are searched with.
#[derive(Clone, Debug)]
pub struct CellLoads {
    /// The cells in the hash's (Morton) order.
    pub cells: Vec<CellLoad>,
    /// Whether cells are of side `2h` (a particle searches the 2x2x2 block
    /// of its octant) rather than `h` (all 27).
    pub halves: bool,
    /// Bits per axis of the cells' keys.
    pub bits: u32,
}

impl CellLoads {
    /// The occupied cells of `sim` with their particles and costs, from its
    /// current neighbour lists, and their particles' octants.
    pub fn of(sim: &Simulation) -> Self {
        let hash = sim.hash();
        let geometry = *hash.geometry();
        let halves = geometry.cell_size == CellSize::TwoH;
        let starts = hash.starts();
        let lists = sim.neighbors();
        let positions = &sim.particles().position;
        debug_assert_eq!(*starts.last().unwrap_or(&0) as usize, lists.len());
        let cells = hash
            .occupied_cells()
            .par_iter()
            .enumerate()
            .map(|(c, &cell)| {
                let range = starts[c] as usize..starts[c + 1] as usize;
                let mut octants = [0u32; 8];
                for &x in &positions[range.clone()] {
                    octants[octant(&geometry, x)] += 1;
                }
                CellLoad {
                    cell,
                    particles: range.len() as u32,
                    cost: range.map(|i| 1 + lists.of(i).len() as u64).sum(),
                    octants,
                }
            })
            .collect();
        CellLoads {
            cells,
            halves,
            bits: super::key_bits(sim),
        }
    }

    /// The stencil offsets octant `o` searches (see [`CellLoad::octants`]).
    fn stencil(&self, o: usize) -> impl Iterator<Item = (usize, I64Vec3)> + '_ {
        OFFSETS.iter().copied().enumerate().filter(move |(_, d)| {
            !self.halves
                || (0..3).all(|a| match d[a] {
                    1 => o >> a & 1 == 1,
                    -1 => o >> a & 1 == 0,
                    _ => true,
                })
        })
    }
}

/// The cells, in curve order, cut into `ranks` contiguous ranges.
#[derive(Clone, Debug)]
pub struct Partition {
    /// The curve the ranges follow.
    pub curve: Curve,
    /// Indices into the loads, in curve order.
    order: Vec<u32>,
    /// Rank `r` owns `order[bounds[r]..bounds[r + 1]]`; non-decreasing,
    /// from 0 to the number of cells.
    bounds: Vec<usize>,
}

/// The cells along a curve with what every cut of it reads: the running
/// costs and where a cut is clean. Computed once per curve, cut for any
/// number of ranks.
#[derive(Clone, Debug)]
pub struct CurveOrder {
    curve: Curve,
    /// Indices into the loads, in curve order.
    order: Vec<u32>,
    /// `prefix[k]`: the cost of the first `k` cells of `order`.
    prefix: Vec<u64>,
    /// `clean[k]`: a cut before cell `k` of `order` is clean ([`clean_cuts`]).
    clean: Vec<bool>,
}

impl CurveOrder {
    /// The cells of `loads` along `curve`.
    pub fn new(loads: &CellLoads, curve: Curve) -> Self {
        let cells = &loads.cells;
        let order = match curve {
            Curve::Morton => (0..cells.len() as u32).collect(),
            Curve::Hilbert => hilbert_order(cells, loads.bits),
        };
        let mut prefix = Vec::with_capacity(cells.len() + 1);
        prefix.push(0u64);
        for &c in &order {
            prefix.push(prefix.last().unwrap() + cells[c as usize].cost);
        }
        let clean = clean_cuts(cells, &order);
        CurveOrder {
            curve,
            order,
            prefix,
            clean,
        }
    }

    /// The cells cut into `ranks` ranges: the cut after rank `r` is at the
    /// cell where the running cost is nearest `(r + 1) / ranks` of the
    /// total (or at a clean cut near it, see [`cuts`]). Integer sums
    /// throughout, so every rank computing it gets the same cuts.
    pub fn cut(&self, ranks: usize) -> Partition {
        assert!(ranks >= 1, "at least one rank");
        Partition {
            curve: self.curve,
            order: self.order.clone(),
            bounds: cuts(&self.prefix, &self.clean, ranks),
        }
    }
}

impl Partition {
    /// Cuts `loads` along `curve` into `ranks` ranges
    /// ([`CurveOrder::cut`]).
    pub fn new(loads: &CellLoads, curve: Curve, ranks: usize) -> Self {
        CurveOrder::new(loads, curve).cut(ranks)
    }

    /// Number of ranks.
    pub fn ranks(&self) -> usize {
        self.bounds.len() - 1
    }

    /// The rank owning each cell, indexed as the loads are.
    pub fn owners(&self) -> Vec<u32> {
        let mut owner = vec![0u32; self.order.len()];
        for r in 0..self.ranks() {
            for &c in &self.order[self.bounds[r]..self.bounds[r + 1]] {
                owner[c as usize] = r as u32;
            }
        }
        owner
    }

    /// The cells (indices into the loads) rank `r` owns, in curve order.
    pub fn cells_of(&self, r: usize) -> &[u32] {
        &self.order[self.bounds[r]..self.bounds[r + 1]]
    }
}

/// The cells (indices into `cells`, of keys with `bits` bits per axis) in
/// Hilbert order, taken from the corner of the occupied cells' box in as
/// few bits as it needs: the curve's top-level octants then split the box
/// only where it is wider than a power of two, not at the key range's
/// centre planes (through the middle of the domain, where a drop on them
/// would be cut in two curve pieces).
fn hilbert_order(cells: &[CellLoad], bits: u32) -> Vec<u32> {
    let mut order: Vec<u32> = (0..cells.len() as u32).collect();
    let Some(first) = cells.first() else {
        return order;
    };
    let lo = cells.iter().fold(first.cell, |m, l| m.min(l.cell));
    let hi = cells.iter().fold(first.cell, |m, l| m.max(l.cell));
    let span = (hi - lo).max_element().max(1) as u64;
    let bits = (u64::BITS - span.leading_zeros()).min(bits);
    let index: Vec<u128> = cells
        .par_iter()
        .map(|l| hilbert_index((l.cell - lo).to_array().map(|c| c as u64), bits))
        .collect();
    // Indices are distinct (cells are), so the order is unique.
    order.par_sort_unstable_by_key(|&c| index[c as usize]);
    order
}

/// Each occupied cell's index in `cells`, by its coordinates.
fn cell_index(cells: &[CellLoad]) -> HashMap<I64Vec3, u32, ahash::RandomState> {
    let hasher = ahash::RandomState::with_seeds(1, 2, 3, 4);
    let mut index = HashMap::with_capacity_and_hasher(cells.len(), hasher);
    index.extend(cells.iter().enumerate().map(|(c, l)| (l.cell, c as u32)));
    index
}

/// For each position `k` of the curve `order` (of `cells`), whether a cut
/// before it is clean: no cell before it has a stencil neighbour at or
/// after it, so the two sides exchange nothing (between two droplets).
pub(super) fn clean_cuts(cells: &[CellLoad], order: &[u32]) -> Vec<bool> {
    let index = cell_index(cells);
    let mut position = vec![0u32; cells.len()];
    for (k, &c) in order.iter().enumerate() {
        position[c as usize] = k as u32;
    }
    // The furthest curve position among each position's stencil cells.
    let reach: Vec<u32> = order
        .par_iter()
        .map(|&c| {
            OFFSETS
                .iter()
                .filter_map(|&o| index.get(&(cells[c as usize].cell + o)))
                .map(|&d| position[d as usize])
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut furthest = 0u32;
    let mut clean = vec![false; order.len()];
    for k in 1..order.len() {
        furthest = furthest.max(reach[k - 1]);
        clean[k] = furthest < k as u32;
    }
    clean
}

/// How far (a fraction of the mean rank cost) a cut may move from its
/// share to fall in a clean gap of the curve ([`clean_cuts`]): between two
/// droplets, so that they end up on different ranks whole and exchange
/// nothing. It bounds the imbalance the gaps add to twice this.
pub const CUT_SLACK: f64 = 0.02;

/// The `ranks + 1` bounds of the ranges for running costs `prefix` (from 0,
/// one more entry than cells), where `gap[k]` says that a cut before cell
/// `k` of the curve is clean ([`clean_cuts`]): each inner cut at the gap nearest
/// its share within [`CUT_SLACK`] of it, else where the running cost is
/// nearest the share; never before the previous cut.
pub(super) fn cuts(prefix: &[u64], gap: &[bool], ranks: usize) -> Vec<usize> {
    let total = prefix[prefix.len() - 1] as u128;
    let targets: Vec<u128> = (1..ranks as u128).map(|r| r * total).collect();
    cuts_to(prefix, gap, &targets)
}

/// [`cuts`] with the running cost before inner cut `r` (1-based) aimed at
/// `targets[r - 1] / ranks` instead of the even share (`targets` are in
/// units of cost times ranks, non-decreasing, `ranks - 1` of them).
pub(super) fn cuts_to(prefix: &[u64], gap: &[bool], targets: &[u128]) -> Vec<usize> {
    let cells = prefix.len() - 1;
    let n = targets.len() as u128 + 1;
    let total = prefix[cells] as u128;
    let slack = (CUT_SLACK * total as f64) as u128;
    let scaled = |k: usize| prefix[k] as u128 * n;
    let mut bounds = vec![0usize];
    for &target in targets {
        let miss = |k: usize| scaled(k).abs_diff(target);
        let at = prefix
            .partition_point(|&p| (p as u128) * n < target)
            .min(cells);
        let nearest = if at > 0 && miss(at - 1) <= miss(at) {
            at - 1
        } else {
            at
        };
        let lo = prefix.partition_point(|&p| (p as u128) * n + slack < target);
        let hi = prefix.partition_point(|&p| (p as u128) * n <= target + slack);
        let in_gap = (lo.max(1)..hi.min(cells))
            .filter(|&k| gap[k])
            .min_by_key(|&k| (miss(k), k));
        bounds.push(in_gap.unwrap_or(nearest).max(*bounds.last().unwrap()));
    }
    bounds.push(cells);
    bounds
}

/// One rank's share of a partition.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct RankLoad {
    /// Rank.
    pub rank: usize,
    /// Cells it owns.
    pub cells: usize,
    /// Particles it owns.
    pub particles: u64,
    /// Its cost (pair terms per stage).
    pub cost: u64,
    /// Foreign particles it receives each step: those of the other ranks'
    /// cells that lie in the stencil of one of its own.
    pub halo: u64,
    /// Its particles it sends each step (counted once per peer).
    pub sent: u64,
    /// Ranks it sends to or receives from.
    pub peers: usize,
}

/// The figures of a partition that decide how it scales.
#[derive(Clone, Debug, Serialize)]
pub struct PartitionReport {
    /// Curve the ranges follow.
    pub curve: Curve,
    /// Number of ranks.
    pub ranks: usize,
    /// Occupied cells.
    pub cells: usize,
    /// Particles.
    pub particles: u64,
    /// Total cost.
    pub cost: u64,
    /// Largest rank cost over the mean, less 1.
    pub imbalance: f64,
    /// Largest rank particle count over the mean, less 1.
    pub particle_imbalance: f64,
    /// Ranks that own no cell.
    pub empty_ranks: usize,
    /// Halo particles of all ranks.
    pub halo: u64,
    /// Halo particles over particles.
    pub halo_fraction: f64,
    /// Largest halo of a rank over its own particles.
    pub max_rank_halo_fraction: f64,
    /// Most peers of a rank.
    pub max_peers: usize,
    /// Mean peers of a rank.
    pub mean_peers: f64,
    /// Bytes the halo exchange moves per step in all
    /// ([`HALO_BYTES_PER_PARTICLE`] per halo particle).
    pub halo_bytes_per_step: u64,
    /// The largest of them one rank receives.
    pub max_rank_halo_bytes_per_step: u64,
    /// Every rank's share.
    #[serde(skip)]
    pub per_rank: Vec<RankLoad>,
}

/// Per-rank sums of the halo pass (integers, so the merge order does not
/// matter).
#[derive(Clone, Debug)]
struct HaloSums {
    halo: Vec<u64>,
    sent: Vec<u64>,
    pairs: Vec<(u32, u32)>,
}

impl HaloSums {
    fn new(ranks: usize) -> Self {
        HaloSums {
            halo: vec![0; ranks],
            sent: vec![0; ranks],
            pairs: Vec::new(),
        }
    }

    /// Adds cell `l` (owned by `own`, with the foreign owners `around` its
    /// stencil): each octant's particles go to every peer its stencil meets.
    fn add_cell(&mut self, loads: &CellLoads, l: &CellLoad, own: u32, around: &[Option<u32>; 27]) {
        let mut peers: Vec<u32> = Vec::new();
        for (o, &count) in l.octants.iter().enumerate().filter(|(_, n)| **n > 0) {
            let mut met: Vec<u32> = loads.stencil(o).filter_map(|(s, _)| around[s]).collect();
            met.sort_unstable();
            met.dedup();
            for &p in &met {
                self.halo[p as usize] += count as u64;
                self.sent[own as usize] += count as u64;
            }
            peers.extend(met);
        }
        peers.sort_unstable();
        peers.dedup();
        self.pairs.extend(peers.into_iter().map(|p| (own, p)));
    }

    fn merge(mut self, other: HaloSums) -> HaloSums {
        for (a, b) in self.halo.iter_mut().zip(other.halo) {
            *a += b;
        }
        for (a, b) in self.sent.iter_mut().zip(other.sent) {
            *a += b;
        }
        self.pairs.extend(other.pairs);
        self
    }
}

/// The owner of each of the 27 cells around `cell` (owned by `own`) that
/// is occupied and owned by another rank, in stencil order.
fn foreign_around(
    cell: I64Vec3,
    own: u32,
    index: &HashMap<I64Vec3, u32, ahash::RandomState>,
    owner: &[u32],
) -> [Option<u32>; 27] {
    OFFSETS.map(|o| {
        index
            .get(&(cell + o))
            .map(|&d| owner[d as usize])
            .filter(|&p| p != own)
    })
}

impl PartitionReport {
    /// The figures of `partition` of `loads`: a particle is in the halo of
    /// each other rank that owns an occupied cell of the stencil it
    /// searches.
    pub fn new(loads: &CellLoads, partition: &Partition) -> Self {
        let ranks = partition.ranks();
        let owner = partition.owners();
        let cells = &loads.cells;
        let index = cell_index(cells);
        let sums = cells
            .par_iter()
            .enumerate()
            .fold(
                || HaloSums::new(ranks),
                |mut s, (c, l)| {
                    let around = foreign_around(l.cell, owner[c], &index, &owner);
                    if around.iter().any(Option::is_some) {
                        s.add_cell(loads, l, owner[c], &around);
                    }
                    s
                },
            )
            .reduce(|| HaloSums::new(ranks), HaloSums::merge);
        let per_rank = rank_loads(cells, partition, sums);
        Self::summarise(partition.curve, cells.len(), per_rank)
    }

    fn summarise(curve: Curve, cells: usize, per_rank: Vec<RankLoad>) -> Self {
        let ranks = per_rank.len();
        let particles: u64 = per_rank.iter().map(|r| r.particles).sum();
        let cost: u64 = per_rank.iter().map(|r| r.cost).sum();
        let halo: u64 = per_rank.iter().map(|r| r.halo).sum();
        let over_mean = |max: u64, total: u64| {
            if total == 0 {
                0.0
            } else {
                max as f64 * ranks as f64 / total as f64 - 1.0
            }
        };
        let max_of = |f: fn(&RankLoad) -> u64| per_rank.iter().map(f).max().unwrap_or(0);
        let max_rank_halo_fraction = per_rank
            .iter()
            .filter(|r| r.particles > 0)
            .map(|r| r.halo as f64 / r.particles as f64)
            .fold(0.0, f64::max);
        PartitionReport {
            curve,
            ranks,
            cells,
            particles,
            cost,
            imbalance: over_mean(max_of(|r| r.cost), cost),
            particle_imbalance: over_mean(max_of(|r| r.particles), particles),
            empty_ranks: per_rank.iter().filter(|r| r.cells == 0).count(),
            halo,
            halo_fraction: halo as f64 / particles.max(1) as f64,
            max_rank_halo_fraction,
            max_peers: per_rank.iter().map(|r| r.peers).max().unwrap_or(0),
            mean_peers: per_rank.iter().map(|r| r.peers).sum::<usize>() as f64 / ranks as f64,
            halo_bytes_per_step: halo * HALO_BYTES_PER_PARTICLE,
            max_rank_halo_bytes_per_step: max_of(|r| r.halo) * HALO_BYTES_PER_PARTICLE,
            per_rank,
        }
    }
}

/// Each rank's cells, particles and cost, with the halo pass's sums and
/// its distinct peers (the ranks it sends to or receives from).
fn rank_loads(loads: &[CellLoad], partition: &Partition, mut sums: HaloSums) -> Vec<RankLoad> {
    let back: Vec<(u32, u32)> = sums.pairs.iter().map(|&(a, b)| (b, a)).collect();
    sums.pairs.extend(back);
    sums.pairs.par_sort_unstable();
    sums.pairs.dedup();
    let mut peers = vec![0usize; partition.ranks()];
    for &(own, _) in &sums.pairs {
        peers[own as usize] += 1;
    }
    (0..partition.ranks())
        .map(|r| {
            let cells = partition.cells_of(r);
            RankLoad {
                rank: r,
                cells: cells.len(),
                particles: cells
                    .iter()
                    .map(|&c| loads[c as usize].particles as u64)
                    .sum(),
                cost: cells.iter().map(|&c| loads[c as usize].cost).sum(),
                halo: sums.halo[r],
                sent: sums.sent[r],
                peers: peers[r],
            }
        })
        .collect()
}

/// The particles of `sim` (indices in its cell order) in the halo of
/// `rank`: those of other ranks' cells whose searched stencil holds an
/// occupied cell of `rank`. What [`RankLoad::halo`] counts, as a set.
/// With wide keys the neighbour search also searches both halves of an axis
/// for particles within `1e-6` cells of their cell's middle; the plan puts
/// them in one octant, so for those rare particles the set can fall short.
pub fn halo_of(
    sim: &Simulation,
    loads: &CellLoads,
    partition: &Partition,
    rank: usize,
) -> Vec<u32> {
    let owner = partition.owners();
    let geometry = *sim.hash().geometry();
    let starts = sim.hash().starts();
    let positions = &sim.particles().position;
    let index = cell_index(&loads.cells);
    let mut halo = Vec::new();
    for (c, l) in loads
        .cells
        .iter()
        .enumerate()
        .filter(|&(c, _)| owner[c] != rank as u32)
    {
        let meets = |o: usize| {
            loads.stencil(o).any(|(_, d)| {
                index
                    .get(&(l.cell + d))
                    .is_some_and(|&e| owner[e as usize] == rank as u32)
            })
        };
        for i in starts[c]..starts[c + 1] {
            if meets(octant(&geometry, positions[i as usize])) {
                halo.push(i);
            }
        }
    }
    halo
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A row of `n` cells along x of side `h` (every particle searches all
    /// 27 neighbours), each with one particle of cost `cost`.
    fn row(n: i64, cost: u64) -> CellLoads {
        let cells = (0..n)
            .map(|x| CellLoad {
                cell: I64Vec3::new(x, 0, 0),
                particles: 1,
                cost,
                octants: [1, 0, 0, 0, 0, 0, 0, 0],
            })
            .collect();
        CellLoads {
            cells,
            halves: false,
            bits: 21,
        }
    }

    /// Every neighbour a rank's particles have on other ranks is in its
    /// halo, and the halo's size is what the report counts.
    fn check_halos(scene: &crate::Scene, curve: Curve, ranks: usize) {
        let sim = Simulation::new(scene);
        let loads = CellLoads::of(&sim);
        let partition = Partition::new(&loads, curve, ranks);
        let report = PartitionReport::new(&loads, &partition);
        let owner = partition.owners();
        let starts = sim.hash().starts();
        let mut rank_of = vec![0u32; sim.particles().len()];
        for (c, &o) in owner.iter().enumerate() {
            rank_of[starts[c] as usize..starts[c + 1] as usize].fill(o);
        }
        for r in 0..ranks {
            let halo: hashbrown::HashSet<u32> =
                halo_of(&sim, &loads, &partition, r).into_iter().collect();
            assert_eq!(halo.len() as u64, report.per_rank[r].halo, "rank {r}");
            for i in (0..rank_of.len()).filter(|&i| rank_of[i] == r as u32) {
                for j in sim.neighbors().of(i) {
                    let foreign = rank_of[j as usize] != r as u32;
                    assert!(
                        !foreign || halo.contains(&j),
                        "rank {r}: neighbour {j} of {i} missing"
                    );
                }
            }
        }
        let owned: u64 = report.per_rank.iter().map(|k| k.particles).sum();
        assert_eq!(owned, sim.particles().len() as u64);
    }

    #[test]
    fn halos_hold_every_neighbour_on_another_rank() {
        let dam = crate::Scene::built_in("dam_break", &["h=0.03".into()]).unwrap();
        let fine =
            crate::Scene::built_in("dam_break", &["h=0.03".into(), "cell_size=\"h\"".into()])
                .unwrap();
        for curve in [Curve::Morton, Curve::Hilbert] {
            for ranks in [2, 3, 7] {
                check_halos(&dam, curve, ranks);
                check_halos(&fine, curve, ranks);
            }
        }
    }

    #[test]
    fn cuts_fall_where_the_running_cost_is_nearest_its_share() {
        // Running costs 0, 1, 2, 10, 11, 12: half of 12 is 6, as far from 2
        // (at 2) as from 10 (at 3); the tie goes to the earlier cut.
        let prefix = [0, 1, 2, 10, 11, 12];
        let none = [false; 5];
        assert_eq!(cuts(&prefix, &none, 2), vec![0, 2, 5]);
        assert_eq!(cuts(&prefix, &none, 1), vec![0, 5]);
    }

    #[test]
    fn cuts_move_into_a_gap_within_the_slack_and_no_farther() {
        // 100 cells of cost 1; a gap before cell 51 (1 % past the half).
        let prefix: Vec<u64> = (0..=100).collect();
        let mut gap = vec![false; 100];
        gap[51] = true;
        assert_eq!(cuts(&prefix, &gap, 2), vec![0, 51, 100]);
        let mut far = vec![false; 100];
        far[60] = true;
        assert_eq!(cuts(&prefix, &far, 2), vec![0, 50, 100]);
    }

    #[test]
    fn a_cut_is_clean_only_when_no_earlier_cell_reaches_past_it() {
        let at = |xs: &[i64]| CellLoads {
            cells: xs
                .iter()
                .map(|&x| row(x + 1, 1).cells[x as usize])
                .collect(),
            halves: false,
            bits: 21,
        };
        // 0, 5, 1: the curve jumps twice, but cell 0 neighbours cell 1 after both jumps.
        let jumping = at(&[0, 5, 1]);
        assert_eq!(
            clean_cuts(&jumping.cells, &[0, 1, 2]),
            [false, false, false]
        );
        let sorted = at(&[0, 1, 5]);
        assert_eq!(clean_cuts(&sorted.cells, &[0, 1, 2]), [false, false, true]);
    }

    #[test]
    fn a_scene_without_cells_partitions_into_empty_ranks() {
        let loads = row(0, 1);
        for curve in [Curve::Morton, Curve::Hilbert] {
            let report = PartitionReport::new(&loads, &Partition::new(&loads, curve, 4));
            assert_eq!((report.cells, report.empty_ranks, report.halo), (0, 4, 0));
        }
    }

    #[test]
    fn more_ranks_than_cells_leave_ranks_empty_but_keep_every_cell_owned() {
        let loads = row(3, 5);
        let p = Partition::new(&loads, Curve::Morton, 8);
        let owned: usize = (0..8).map(|r| p.cells_of(r).len()).sum();
        assert_eq!(owned, 3);
        let report = PartitionReport::new(&loads, &p);
        assert_eq!(report.empty_ranks, 5);
        assert_eq!(report.cost, 15);
    }

    #[test]
    fn a_row_of_cells_cut_in_two_exchanges_one_cell_each_way() {
        let loads = row(10, 4);
        let p = Partition::new(&loads, Curve::Morton, 2);
        let report = PartitionReport::new(&loads, &p);
        assert_eq!(report.per_rank[0].cells, 5);
        assert_eq!(report.per_rank[0].halo, 1);
        assert_eq!(report.per_rank[1].halo, 1);
        assert_eq!(report.per_rank[0].peers, 1);
        assert_eq!(report.imbalance, 0.0);
        assert_eq!(report.halo_bytes_per_step, 2 * HALO_BYTES_PER_PARTICLE);
    }

    #[test]
    fn particles_of_a_2h_cell_are_sent_only_from_the_octants_facing_the_peer() {
        // Two cells along x; the left one's particles: 3 in its lower-x
        // half (octant 0), 2 in its upper-x half (octant 1); the right
        // one's particle in its upper-x half.
        let mut loads = row(2, 1);
        loads.halves = true;
        loads.cells[0].particles = 5;
        loads.cells[0].octants = [3, 2, 0, 0, 0, 0, 0, 0];
        loads.cells[1].octants = [0, 1, 0, 0, 0, 0, 0, 0];
        let p = Partition::new(&loads, Curve::Morton, 2);
        let report = PartitionReport::new(&loads, &p);
        assert_eq!(
            report.per_rank[1].halo, 2,
            "only the upper-x half faces rank 1"
        );
        assert_eq!(
            report.per_rank[0].halo, 0,
            "rank 1's particle is in its upper-x half"
        );
        assert_eq!(report.per_rank[1].peers, 1, "rank 1 receives from rank 0");
    }
}
