//! Consumes a set of occupied cells and one table variant (key order and
//! width, hash function, probing, capacity) and produces a [`Profile`]: the
//! probe lengths of the lookups a neighbour pass makes on that table, with
//! the textbook expectation beside them. The `hash-profile` tool sweeps it.

use std::time::Instant;

use glam::I64Vec3;
use hashbrown::HashSet;

use super::OFFSETS;
use super::morton::CellKey;
use super::order::KeyOrder;
use super::stats::{ProbeHistogram, longest_cluster};
use super::table::{CellTable, HashFunction, MAX_LOAD_LIMIT, Probing, TableConfig};

/// The lookups a neighbour pass makes over `cells`: for each cell, its 27
/// stencil cells, in the pass's order ([`OFFSETS`]); `true` where the cell is occupied.
/// Stencil cells outside the range of keys `K` are left out.
pub fn stencil_lookups<K: CellKey>(cells: &[I64Vec3]) -> Vec<(I64Vec3, bool)> {
    let occupied: HashSet<I64Vec3> = cells.iter().copied().collect();
    let mut out = Vec::with_capacity(cells.len() * 27);
    for &c in cells {
        for o in OFFSETS {
            let n = c + o;
            if K::in_range(n) {
                out.push((n, occupied.contains(&n)));
            }
        }
    }
    out
}

/// Knuth's expected probes of linear probing with random keys at load
/// `a` (The Art of Computer Programming 3, sec. 6.4): `(1 + 1/(1-a)) / 2`
/// per successful lookup and `(1 + 1/(1-a)^2) / 2` per unsuccessful one.
pub fn knuth_linear(a: f64) -> (f64, f64) {
    (
        0.5 * (1.0 + 1.0 / (1.0 - a)),
        0.5 * (1.0 + 1.0 / ((1.0 - a) * (1.0 - a))),
    )
}

/// The measured behaviour of one table variant on one cell set.
#[derive(Clone, Debug, PartialEq)]
pub struct Profile {
    /// Occupied cells stored.
    pub cells: usize,
    /// Slots.
    pub capacity: usize,
    /// `cells / capacity`.
    pub load: f64,
    /// Probes of the stencil lookups that found their cell.
    pub hits: ProbeHistogram,
    /// Probes of the stencil lookups of empty cells.
    pub misses: ProbeHistogram,
    /// Probes each key's insert took.
    pub inserts: ProbeHistogram,
    /// Longest run of occupied slots.
    pub longest_cluster: usize,
    /// Wall time per lookup over the whole stencil stream (ns), the best of
    /// `repeats` passes.
    pub ns_per_lookup: f64,
}

/// Builds the table of `cells` with `capacity` slots (a power of two
/// holding them under [`MAX_LOAD_LIMIT`]) under `order`, `hash` and
/// `probing`, then runs the `lookups` (from [`stencil_lookups`]) through it
/// `repeats` times. [`HashFunction::Teschner`] hashes coordinates decoded
/// from Morton keys, so it is always keyed by Morton code.
pub fn profile(
    cells: &[I64Vec3],
    lookups: &[(I64Vec3, bool)],
    order: KeyOrder,
    hash: HashFunction,
    probing: Probing,
    capacity: usize,
    repeats: usize,
) -> Profile {
    let order = if hash == HashFunction::Teschner {
        KeyOrder::Morton
    } else {
        order
    };
    let variant = Variant {
        hash,
        probing,
        capacity,
        repeats,
    };
    profile_keyed(cells, lookups, |c| order.key(c), variant)
}

/// The table choices of one [`profile_keyed`] run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Variant {
    /// Home-slot function.
    pub hash: HashFunction,
    /// Probe sequence.
    pub probing: Probing,
    /// Slots: a power of two holding the cells under [`MAX_LOAD_LIMIT`].
    pub capacity: usize,
    /// Timing passes (the best is kept).
    pub repeats: usize,
}

/// [`profile`] with any key: `key` names each cell (a [`KeyOrder`], or the
/// wide Morton key [`CellKey::encode_unchecked`] of `u128`).
pub fn profile_keyed<K: CellKey>(
    cells: &[I64Vec3],
    lookups: &[(I64Vec3, bool)],
    key: impl Fn(I64Vec3) -> K,
    variant: Variant,
) -> Profile {
    let Variant {
        hash,
        probing,
        capacity,
        repeats,
    } = variant;
    let config = TableConfig {
        hash,
        probing,
        max_load: MAX_LOAD_LIMIT,
    };
    let mut table = CellTable::new(config);
    let entries = cells
        .iter()
        .enumerate()
        .map(|(i, &c)| (key(c), i as u32, i as u32 + 1));
    table.rebuild_with_capacity(capacity, cells.len(), entries);
    let mut inserts = ProbeHistogram::default();
    for &c in cells {
        inserts.record(table.find_counting(key(c)).1);
    }
    let keys: Vec<K> = lookups.iter().map(|&(c, _)| key(c)).collect();
    let (mut hits, mut misses) = (ProbeHistogram::default(), ProbeHistogram::default());
    for (&key, &(_, occupied)) in keys.iter().zip(lookups) {
        let (found, probes) = table.find_counting(key);
        debug_assert_eq!(found.is_some(), occupied);
        if found.is_some() {
            hits.record(probes);
        } else {
            misses.record(probes);
        }
    }
    let ns_per_lookup = time_lookups(&keys, repeats, |k| table.find(k).map_or(0, |r| r.end));
    Profile {
        cells: table.len(),
        capacity: table.capacity(),
        load: table.load(),
        hits,
        misses,
        inserts,
        longest_cluster: longest_cluster(&table),
        ns_per_lookup,
    }
}

/// The best time per lookup (ns) of `repeats` passes of `find` over `keys`.
pub fn time_lookups<K: Copy>(keys: &[K], repeats: usize, find: impl Fn(K) -> u32) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..repeats.max(1) {
        let start = Instant::now();
        let mut sum = 0u64;
        for &k in keys {
            sum = sum.wrapping_add(find(std::hint::black_box(k)) as u64);
        }
        std::hint::black_box(sum);
        best = best.min(start.elapsed().as_secs_f64() * 1e9 / keys.len().max(1) as f64);
    }
    best
}

/// The smallest power-of-two capacity at which `cells` occupied cells load
/// the table to at most `load`.
pub fn capacity_for_load(cells: usize, load: f64) -> usize {
    CellTable::<u64>::capacity_for(cells, load.min(MAX_LOAD_LIMIT))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hash::morton;

    /// Random keys behave as Knuth's analysis says: at load 0.5, 1.5 probes
    /// per hit and 2.5 per miss (within a few percent).
    #[test]
    fn random_keys_match_the_textbook_curve_at_load_one_half() {
        let mut rng = crate::random::SplitMix64::new(0x9e37_79b9_7f4a_7c15);
        let mut next = move || rng.next_u64();
        let capacity = 1 << 16;
        let mut table = CellTable::new(TableConfig {
            hash: HashFunction::Murmur,
            probing: Probing::Linear,
            max_load: 0.5,
        });
        let keys: Vec<u64> = (0..capacity / 2).map(|_| next() >> 1).collect();
        table.rebuild_with_capacity(capacity, keys.len(), keys.iter().map(|&k| (k, 0, 1)));
        let mut hits = ProbeHistogram::default();
        for &k in &keys {
            hits.record(table.find_counting(k).1);
        }
        let mut misses = ProbeHistogram::default();
        for _ in 0..100_000 {
            let (found, probes) = table.find_counting(next() >> 1);
            assert!(found.is_none());
            misses.record(probes);
        }
        let (hit, miss) = knuth_linear(0.5);
        assert!(
            (hits.mean() / hit - 1.0).abs() < 0.03,
            "hits {} vs {hit}",
            hits.mean()
        );
        assert!(
            (misses.mean() / miss - 1.0).abs() < 0.05,
            "misses {} vs {miss}",
            misses.mean()
        );
    }

    #[test]
    fn wide_keys_probe_a_far_block_like_narrow_keys_near_the_origin() {
        let block = |origin: I64Vec3| -> Vec<I64Vec3> {
            (0..4096)
                .map(|n| origin + I64Vec3::new(n % 16, (n / 16) % 16, n / 256))
                .collect()
        };
        let near = block(I64Vec3::ZERO);
        let far = block(I64Vec3::new(900_000_000, -3_000_000, 1 << 29));
        let variant = Variant {
            hash: HashFunction::Fibonacci,
            probing: Probing::Linear,
            capacity: 16384,
            repeats: 1,
        };
        let narrow = profile_keyed(
            &near,
            &stencil_lookups::<u64>(&near),
            morton::encode_unchecked,
            variant,
        );
        let wide = profile_keyed(
            &far,
            &stencil_lookups::<u128>(&far),
            u128::encode_unchecked,
            variant,
        );
        assert_eq!(wide.hits.total(), narrow.hits.total());
        assert!(
            wide.misses.mean() < 1.5 * narrow.misses.mean().max(1.2),
            "{} vs {}",
            wide.misses.mean(),
            narrow.misses.mean()
        );
    }

    #[test]
    fn stencil_lookups_of_one_cell_are_one_hit_and_26_misses() {
        let lookups = stencil_lookups::<u64>(&[I64Vec3::ZERO]);
        assert_eq!(lookups.len(), 27);
        assert_eq!(lookups.iter().filter(|l| l.1).count(), 1);
    }

    #[test]
    fn profile_counts_every_lookup_of_a_block() {
        let cells: Vec<I64Vec3> = (0..64)
            .map(|n| I64Vec3::new(n % 4, (n / 4) % 4, n / 16))
            .collect();
        let lookups = stencil_lookups::<u64>(&cells);
        for hash in HashFunction::ALL {
            for order in KeyOrder::ALL {
                let p = profile(&cells, &lookups, order, hash, Probing::Linear, 128, 1);
                assert_eq!(p.hits.total() + p.misses.total(), lookups.len() as u64);
                assert_eq!(p.inserts.total(), 64);
                assert_eq!(p.load, 0.5);
            }
        }
    }
}
