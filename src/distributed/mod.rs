//! Consumes a simulation's occupied cells and produces what a run over
//! several processes needs to plan: the ranks' contiguous ranges of the
//! cells along a space-filling curve, with their loads and halos
//! ([`partition`]). `sparsph partition` prints
//! these figures for a scene without running it.

pub mod partition;

pub use partition::{CellLoad, CellLoads, Curve, CurveOrder, Partition, PartitionReport, RankLoad};

use crate::Simulation;
use crate::hash::KeyWidth;
use crate::hash::morton::{BITS_PER_AXIS, WIDE_BITS_PER_AXIS};

/// Bits per axis of the cell keys of `sim`'s hash (the coordinates a curve
/// position is computed from span that many bits).
pub fn key_bits(sim: &Simulation) -> u32 {
    match sim.hash().geometry().key {
        KeyWidth::Narrow => BITS_PER_AXIS,
        KeyWidth::Wide => WIDE_BITS_PER_AXIS,
    }
}

/// The partition of `sim`'s current cells along `curve` for each rank
/// count of `ranks`, from one pass over its neighbour lists and one
/// ordering along the curve.
pub fn plan(sim: &Simulation, curve: Curve, ranks: &[usize]) -> Vec<PartitionReport> {
    let loads = CellLoads::of(sim);
    let along = CurveOrder::new(&loads, curve);
    ranks
        .iter()
        .map(|&n| PartitionReport::new(&loads, &along.cut(n)))
        .collect()
}
