//! Consumes one Morton key and one tie (the particle's id) per particle
//! (keys of either width, [`CellKey`]) and produces the permutation that
//! sorts the particles by (key, tie) (an LSD radix sort, or, when few keys
//! changed since the last sort, a radix sort of the changed ones merged into
//! the rest), so that the particles of a cell become contiguous, in id order.
//!
//! The order inside a cell is where the density and force sums meet their
//! neighbours, so it must not depend on the particles' history: by id, a
//! process holding part of the particles (a rank of a distributed run)
//! orders a cell's particles as one holding all of them does.

use super::morton::CellKey;

/// Reusable buffers of the incremental sort, its radix sort's second
/// copy of the keys and indices among them (kept, so that a step's sort
/// of the moved keys does not leave the allocator a hole of a new size
/// each step). The full sort's second copy (12 bytes per key, 20 with
/// 128-bit keys) is allocated by each call and freed at its end rather
/// than kept: a full sort of the particles is rare (the first, after
/// removals or large moves, and when the skin is dropped and every key
/// changes).
#[derive(Clone, Debug)]
pub struct KeySorter<K: CellKey = u64> {
    moved_keys: Vec<K>,
    moved_ties: Vec<u32>,
    moved_order: Vec<u32>,
    spare_keys: Vec<K>,
    spare_order: Vec<u32>,
}

impl<K: CellKey> Default for KeySorter<K> {
    fn default() -> Self {
        KeySorter {
            moved_keys: Vec::new(),
            moved_ties: Vec::new(),
            moved_order: Vec::new(),
            spare_keys: Vec::new(),
            spare_order: Vec::new(),
        }
    }
}

/// Bits of one radix digit.
const DIGIT_BITS: u32 = 8;
const BUCKETS: usize = 1 << DIGIT_BITS;

impl<K: CellKey> KeySorter<K> {
    /// Sorts `keys` in place by (key, `ties`), stably, and writes into
    /// `order` the index each sorted key had before: afterwards
    /// `keys[i] == old_keys[order[i]]`. Returns `false` (and leaves `order`
    /// as the identity) when `keys` was already in that order.
    ///
    /// Digits (bytes) on which all keys (or all ties) agree are skipped, so
    /// a compact block of cells costs two or three passes for the keys, not
    /// eight (or sixteen for wide keys), and the ties of 10^7 particles
    /// three more.
    pub fn sort(&mut self, keys: &mut [K], ties: &[u32], order: &mut Vec<u32>) -> bool {
        radix_sort(keys, ties, order, &mut Vec::new(), &mut Vec::new())
    }

    /// Like [`KeySorter::sort`] (same `keys` and `order` afterwards), for
    /// keys of which only those at the ascending, distinct indices `moved`
    /// may be out of place: the others must be in non-decreasing order, as
    /// when they kept the key of the last sort. Returns `None`, leaving
    /// `keys` as they were, when they are not; else whether the order
    /// changed.
    ///
    /// The moved keys are radix sorted by themselves, then merged from the
    /// back with the compacted rest. Both runs are ordered by (key, tie,
    /// index) and so is the merge: the result is exactly the full sort's. The
    /// rest is handled a run (the keys between two moved ones) at a time,
    /// with slice checks and copies rather than a branch per key: about
    /// three passes over `keys` plus a sort of the moved ones and a search
    /// per moved key.
    pub fn sort_moved(
        &mut self,
        keys: &mut [K],
        ties: &[u32],
        moved: &[u32],
        order: &mut Vec<u32>,
    ) -> Option<bool> {
        let n = keys.len();
        assert!(n <= u32::MAX as usize, "at most 2^32 - 1 particles");
        debug_assert!(
            moved.windows(2).all(|w| w[0] < w[1]) && moved.last().is_none_or(|&m| (m as usize) < n)
        );
        // The runs of keys that stayed: before, between and after the moved.
        let runs = || {
            let ends = moved.iter().map(|&m| m as usize).chain([n]);
            let starts = [0].into_iter().chain(moved.iter().map(|&m| m as usize + 1));
            starts.zip(ends).filter(|(s, e)| s < e).map(|(s, e)| s..e)
        };
        let mut last = (K::ZERO, 0);
        for run in runs() {
            let (first, end) = ((keys[run.start], ties[run.start]), run.end - 1);
            if first < last || !in_order(&keys[run.clone()], &ties[run]) {
                return None;
            }
            last = (keys[end], ties[end]);
        }
        let mut moved_keys = std::mem::take(&mut self.moved_keys);
        moved_keys.clear();
        moved_keys.extend(moved.iter().map(|&m| keys[m as usize]));
        let mut moved_ties = std::mem::take(&mut self.moved_ties);
        moved_ties.clear();
        moved_ties.extend(moved.iter().map(|&m| ties[m as usize]));
        let mut moved_order = std::mem::take(&mut self.moved_order);
        radix_sort(
            &mut moved_keys,
            &moved_ties,
            &mut moved_order,
            &mut self.spare_keys,
            &mut self.spare_order,
        );
        // Now `moved_keys` is sorted and `moved_order` holds the indices.
        for t in moved_order.iter_mut() {
            *t = moved[*t as usize];
        }
        // Compact the keys that stayed to the front, with their indices.
        order.clear();
        order.resize(n, 0);
        let mut stayed = 0;
        for run in runs() {
            let len = run.len();
            keys.copy_within(run.clone(), stayed);
            for (o, i) in order[stayed..stayed + len].iter_mut().zip(run) {
                *o = i as u32;
            }
            stayed += len;
        }
        // Merge from the back: each moved key goes after the stayed ones
        // not greater than it, which move up by the moved keys still to
        // place (one copy of a block each). The order is the identity
        // exactly when every moved key lands at its own index (the others
        // then fill the rest in order).
        let mut a = stayed;
        let mut changed = false;
        for b in (1..=moved.len()).rev() {
            let (key, index) = (moved_keys[b - 1], moved_order[b - 1]);
            let below = first_greater(&keys[..a], &order[..a], ties, (key, index));
            keys.copy_within(below..a, below + b);
            order.copy_within(below..a, below + b);
            let w = below + b - 1;
            keys[w] = key;
            order[w] = index;
            changed |= w != index as usize;
            a = below;
        }
        debug_assert!(keys.is_sorted());
        self.moved_keys = moved_keys;
        self.moved_ties = moved_ties;
        self.moved_order = moved_order;
        Some(changed)
    }

    /// Bytes held by the scratch buffers.
    pub fn allocated_bytes(&self) -> usize {
        self.moved_keys.capacity() * size_of::<K>()
            + (self.moved_ties.capacity() + self.moved_order.capacity()) * size_of::<u32>()
            + self.spare_keys.capacity() * size_of::<K>()
            + self.spare_order.capacity() * size_of::<u32>()
    }
}

/// The radix sort of [`KeySorter::sort`]: the keys and their indices are
/// moved together, digit by digit, between `keys` and `order` and the
/// spare copies (grown to the keys' count), 12 bytes a key beside them
/// (20 with 128-bit keys; as (key, index) pairs it took 32).
fn radix_sort<K: CellKey>(
    keys: &mut [K],
    ties: &[u32],
    order: &mut Vec<u32>,
    spare_keys: &mut Vec<K>,
    spare_order: &mut Vec<u32>,
) -> bool {
    let n = keys.len();
    assert!(n <= u32::MAX as usize, "at most 2^32 - 1 particles");
    assert_eq!(ties.len(), n, "one tie per key");
    order.clear();
    order.extend(0..n as u32);
    if in_order(keys, ties) {
        return false;
    }
    spare_keys.clear();
    spare_keys.resize(n, K::ZERO);
    spare_order.clear();
    spare_order.resize(n, 0);
    let mut from = (&mut *keys, order.as_mut_slice());
    let mut into = (spare_keys.as_mut_slice(), spare_order.as_mut_slice());
    let mut passes = 0;
    // Least significant first: the ties, then the keys.
    let tie_varying = varying_bits(ties.iter().map(|&t| t as u64));
    for shift in (0..u32::BITS).step_by(DIGIT_BITS as usize) {
        if (tie_varying >> shift) & (BUCKETS as u64 - 1) != 0 {
            let digit = |_: K, i: u32| (ties[i as usize] >> shift) as usize & (BUCKETS - 1);
            radix_pass(&mut from, &mut into, digit);
            passes += 1;
        }
    }
    let (all_or, all_and) = from
        .0
        .iter()
        .fold((K::ZERO, !K::ZERO), |(o, a), &k| (o | k, a & k));
    let varying = all_or ^ all_and;
    for shift in (0..K::BITS).step_by(DIGIT_BITS as usize) {
        if (varying >> shift).low_u64() & (BUCKETS as u64 - 1) != 0 {
            let digit = |k: K, _: u32| ((k >> shift).low_u64() as usize) & (BUCKETS - 1);
            radix_pass(&mut from, &mut into, digit);
            passes += 1;
        }
    }
    if passes % 2 == 1 {
        into.0.copy_from_slice(from.0);
        into.1.copy_from_slice(from.1);
    }
    debug_assert!(keys.is_sorted());
    true
}

/// True when `keys` and `ties` are in (key, tie) order.
fn in_order<K: CellKey>(keys: &[K], ties: &[u32]) -> bool {
    keys.windows(2)
        .zip(ties.windows(2))
        .all(|(k, t)| (k[0], t[0]) <= (k[1], t[1]))
}

/// The bits on which `values` differ.
fn varying_bits(values: impl Iterator<Item = u64>) -> u64 {
    let (or, and) = values.fold((0, !0), |(o, a), v| (o | v, a & v));
    or ^ and
}

/// One stable counting pass of the radix sort: the keys and indices of
/// `from` ordered by `digit` into `into`, which then become `from` (and
/// `from` the buffers for the next pass).
fn radix_pass<'a, K: CellKey>(
    from: &mut (&'a mut [K], &'a mut [u32]),
    into: &mut (&'a mut [K], &'a mut [u32]),
    digit: impl Fn(K, u32) -> usize,
) {
    let mut offsets = [0usize; BUCKETS];
    for (&k, &i) in from.0.iter().zip(from.1.iter()) {
        offsets[digit(k, i)] += 1;
    }
    let mut running = 0;
    for o in offsets.iter_mut() {
        let count = *o;
        *o = running;
        running += count;
    }
    for (&k, &i) in from.0.iter().zip(from.1.iter()) {
        let d = digit(k, i);
        into.0[offsets[d]] = k;
        into.1[offsets[d]] = i;
        offsets[d] += 1;
    }
    std::mem::swap(from, into);
}

/// The first position in `keys`/`order` (sorted by (key, tie, index), the
/// ties of the indices being `ties`) whose triple is greater than that of
/// `pair`, searched from the end by doubling steps and then bisection: the
/// moved keys are merged from the back, so the answer is usually near the
/// end.
fn first_greater<K: CellKey>(keys: &[K], order: &[u32], ties: &[u32], pair: (K, u32)) -> usize {
    let triple = |k: K, i: u32| (k, ties[i as usize], i);
    let target = triple(pair.0, pair.1);
    let greater = |i: usize| triple(keys[i], order[i]) > target;
    // Invariant: every position from `hi` on holds a greater pair.
    let mut hi = keys.len();
    let mut step = 1;
    while hi > 0 && greater(hi - 1) {
        let next = hi.saturating_sub(step);
        if greater(next) {
            hi = next;
            step *= 2;
        } else {
            let mut lo = next;
            // `lo` is not greater, `hi - 1` is: bisect between them.
            while hi - lo > 1 {
                let mid = lo + (hi - lo) / 2;
                if greater(mid) {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            return hi;
        }
    }
    hi
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::random::SplitMix64;

    /// Ties drawn from few values (so that equal ties meet equal keys),
    /// spread over all four bytes.
    fn few_ties(n: usize, seed: u64) -> Vec<u32> {
        let mut rng = SplitMix64::new(seed);
        (0..n)
            .map(|_| (rng.next_u64() % 7) as u32 * 0x0101_0101)
            .collect()
    }

    /// Checks the sort of `keys` by (key, tie) against the standard sort of
    /// (key, tie, index), with ties that are the identity (a stable sort by
    /// key) and with ties that repeat.
    fn check<K: CellKey>(keys: Vec<K>) {
        let identity: Vec<u32> = (0..keys.len() as u32).collect();
        for ties in [identity, few_ties(keys.len(), 5)] {
            let mut sorted = keys.clone();
            let mut order = Vec::new();
            KeySorter::default().sort(&mut sorted, &ties, &mut order);
            let mut expected: Vec<(K, u32, u32)> = keys
                .iter()
                .zip(&ties)
                .zip(0..)
                .map(|((&k, &t), i)| (k, t, i))
                .collect();
            expected.sort();
            assert_eq!(sorted, expected.iter().map(|p| p.0).collect::<Vec<_>>());
            assert_eq!(order, expected.iter().map(|p| p.2).collect::<Vec<_>>());
        }
    }

    /// Keys sorted by (key, tie), with the given ties.
    fn sorted_by_key_and_tie<K: CellKey>(keys: &mut [K], ties: &mut [u32]) {
        let mut pairs: Vec<(K, u32)> = keys.iter().copied().zip(ties.iter().copied()).collect();
        pairs.sort();
        for ((k, t), (pk, pt)) in keys.iter_mut().zip(ties.iter_mut()).zip(pairs) {
            (*k, *t) = (pk, pt);
        }
    }

    #[test]
    fn sort_is_stable_and_matches_the_standard_sort() {
        let mut rng = SplitMix64::new(0x1234_5678_9abc_def0);
        let mut next = || rng.next_u64();
        check((0..5000).map(|_| next() >> 1).collect());
        check((0..5000).map(|_| next() % 17).collect());
        check((0..5000).map(|_| (next() % 5) << 40 | 7).collect());
    }

    #[test]
    fn wide_keys_sort_stably_and_match_the_standard_sort() {
        let mut rng = SplitMix64::new(0x0bad_5eed_1234_5678);
        let mut next = || (rng.next_u64() as u128) << 64 | rng.next_u64() as u128;
        check((0..5000).map(|_| next() >> 2).collect());
        check((0..5000).map(|_| next() % 17).collect());
        // Keys that differ only above bit 64, or only in the top digit.
        check((0..5000).map(|_| (next() % 5) << 100 | 7).collect());
        check(
            (0..5000)
                .map(|_| (next() % 3) << 120 | (next() % 4) << 60)
                .collect(),
        );
        check(vec![(1u128 << 126) - 1, 0, 1 << 64, (1 << 64) - 1]);
    }

    /// Sorts `old` (with repeating ties) by (key, tie), changes the keys
    /// `change` picks, lists them (and, where `extra` says, some unchanged
    /// ones: listing more indices than changed is allowed) and checks that
    /// the sort of the moved keys gives exactly the full sort's result.
    fn check_moved<K: CellKey>(
        sorter: &mut KeySorter<K>,
        mut old: Vec<K>,
        mut change: impl FnMut(K) -> Option<K>,
        mut extra: impl FnMut() -> bool,
        seed: u64,
    ) {
        let mut ties = few_ties(old.len(), seed);
        sorted_by_key_and_tie(&mut old, &mut ties);
        let mut keys = old.clone();
        let mut moved = Vec::new();
        for (i, k) in keys.iter_mut().enumerate() {
            if let Some(new) = change(*k) {
                *k = new;
                if *k != old[i] || extra() {
                    moved.push(i as u32);
                }
            }
        }
        let (mut expected, mut expected_order) = (keys.clone(), Vec::new());
        let changed = KeySorter::default().sort(&mut expected, &ties, &mut expected_order);
        let mut order = Vec::new();
        let got = sorter.sort_moved(&mut keys, &ties, &moved, &mut order);
        assert_eq!(got, Some(changed));
        assert_eq!(keys, expected);
        assert_eq!(order, expected_order);
    }

    #[test]
    fn sorting_moved_wide_keys_matches_the_full_sort() {
        let mut rng = SplitMix64::new(0x2545_f491_4f6c_dd1d);
        let mut sorter = KeySorter::<u128>::default();
        for round in 0..30 {
            let n = 1 + (rng.next_u64() % 3000) as usize;
            let shift = (round * 4) % 120;
            let old: Vec<u128> = (0..n)
                .map(|_| ((rng.next_u64() % 64) as u128) << shift)
                .collect();
            let mut draws = SplitMix64::new(round);
            let change = |_| {
                draws
                    .next_u64()
                    .is_multiple_of(8)
                    .then(|| ((draws.next_u64() % 64) as u128) << shift)
            };
            check_moved(&mut sorter, old, change, || true, round);
        }
    }

    #[test]
    fn sorting_the_moved_keys_matches_the_full_sort() {
        let mut rng = SplitMix64::new(0x9e37_79b9_7f4a_7c15);
        let mut sorter = KeySorter::<u64>::default();
        for round in 0..50 {
            let n = 1 + (rng.next_u64() % 3000) as usize;
            let old: Vec<u64> = (0..n)
                .map(|_| (rng.next_u64() % 64) << (round % 40))
                .collect();
            let mut draws = SplitMix64::new(round);
            let change = |_| {
                draws
                    .next_u64()
                    .is_multiple_of(8)
                    .then(|| (draws.next_u64() % 64) << (round % 40))
            };
            let mut coin = SplitMix64::new(round + 100);
            check_moved(
                &mut sorter,
                old,
                change,
                || coin.next_u64().is_multiple_of(2),
                round,
            );
        }
        let (mut keys, ties) = (vec![1, 5, 2, 9], [0, 1, 2, 3]);
        let mut order = Vec::new();
        assert_eq!(sorter.sort_moved(&mut keys, &ties, &[], &mut order), None);
        assert_eq!(keys, [1, 5, 2, 9]);
        assert_eq!(
            sorter.sort_moved(&mut keys, &ties, &[1], &mut order),
            Some(true)
        );
        assert_eq!((keys, order), (vec![1, 2, 5, 9], vec![0, 2, 1, 3]));
    }

    #[test]
    fn a_cell_keeps_its_particles_in_tie_order_whatever_their_history() {
        // Cells 3 and 7 each send a particle into cell 5, which holds ids 4
        // and 6: the cell is in id order, not in the order they came from.
        let (mut keys, ties) = (vec![5u64, 5, 5, 5], [9, 4, 6, 1]);
        let mut order = Vec::new();
        let mut sorter = KeySorter::default();
        assert_eq!(
            sorter.sort_moved(&mut keys, &ties, &[0, 3], &mut order),
            Some(true)
        );
        assert_eq!(order, [3, 1, 2, 0]);
    }

    #[test]
    fn the_search_from_the_back_finds_the_first_greater_pair() {
        let keys = [1u64, 3, 3, 3, 7, 7, 9];
        let order = [4u32, 0, 2, 5, 1, 3, 6];
        let ties = [0u32, 2, 2, 5, 7, 7, 9, 9];
        for key in 0..11 {
            for index in 0..8 {
                let pair = (key, index);
                let triple = |k, i: u32| (k, ties[i as usize], i);
                let expected = (0..keys.len())
                    .find(|&i| triple(keys[i], order[i]) > triple(key, index))
                    .unwrap_or(keys.len());
                assert_eq!(
                    first_greater(&keys, &order, &ties, pair),
                    expected,
                    "{pair:?}"
                );
                for len in 0..keys.len() {
                    let expected = expected.min(len);
                    let got = first_greater(&keys[..len], &order[..len], &ties, pair);
                    assert_eq!(got, expected);
                }
            }
        }
    }

    #[test]
    fn sorted_input_is_left_alone() {
        let mut keys = vec![1u64, 2, 2, 9];
        let mut order = Vec::new();
        assert!(!KeySorter::default().sort(&mut keys, &[5, 1, 3, 0], &mut order));
        assert_eq!(order, [0, 1, 2, 3]);
        assert!(KeySorter::default().sort(&mut keys, &[5, 3, 1, 0], &mut order));
        assert_eq!(order, [0, 2, 1, 3]);
    }

    #[test]
    fn empty_and_single_inputs_sort() {
        check::<u64>(vec![]);
        check::<u64>(vec![42]);
        check(vec![u64::MAX >> 1, 0]);
    }
}
