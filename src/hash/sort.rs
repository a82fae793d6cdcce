//! Consumes one Morton key per particle (either width, [`CellKey`]) and produces the stable permutation
//! that sorts the particles by key (an LSD radix sort, or, when few keys
//! changed since the last sort, a radix sort of the changed ones merged into
//! the rest), so that the particles of a cell become contiguous.

use super::morton::CellKey;

/// Reusable buffers of the incremental sort. The full sort's two buffers
/// of (key, index) pairs (32 bytes per key) are allocated by each call and
/// freed at its end rather than kept: a full sort of the particles is rare
/// (the first, and after removals or large moves), and holding them would
/// cost a hash an eighth of its memory on the 10^6-point lattice.
#[derive(Clone, Debug)]
pub struct KeySorter<K: CellKey = u64> {
    moved_keys: Vec<K>,
    moved_order: Vec<u32>,
}

impl<K: CellKey> Default for KeySorter<K> {
    fn default() -> Self {
        KeySorter {
            moved_keys: Vec::new(),
            moved_order: Vec::new(),
        }
    }
}

/// Bits of one radix digit.
const DIGIT_BITS: u32 = 8;
const BUCKETS: usize = 1 << DIGIT_BITS;

impl<K: CellKey> KeySorter<K> {
    /// Sorts `keys` in place, stably, and writes into `order` the index each
    /// sorted key had before: afterwards `keys[i] == old_keys[order[i]]`.
    /// Returns `false` (and leaves `order` as the identity) when `keys` was
    /// already sorted.
    ///
    /// Digits (bytes) on which all keys agree are skipped, so a compact block
    /// of cells costs two or three passes, not eight (or sixteen for wide
    /// keys).
    pub fn sort(&mut self, keys: &mut [K], order: &mut Vec<u32>) -> bool {
        let n = keys.len();
        assert!(n <= u32::MAX as usize, "at most 2^32 - 1 particles");
        order.clear();
        order.extend(0..n as u32);
        if keys.is_sorted() {
            return false;
        }
        let (all_or, all_and) = keys
            .iter()
            .fold((K::ZERO, !K::ZERO), |(o, a), &k| (o | k, a & k));
        let varying = all_or ^ all_and;

        let mut pairs: Vec<(K, u32)> = keys.iter().copied().zip(0..n as u32).collect();
        let mut scratch = vec![(K::ZERO, 0); n];
        for pass in 0..(K::BITS / DIGIT_BITS) {
            let shift = pass * DIGIT_BITS;
            if (varying >> shift).low_u64() & (BUCKETS as u64 - 1) == 0 {
                continue;
            }
            let digit = |k: K| ((k >> shift).low_u64() as usize) & (BUCKETS - 1);
            let mut offsets = [0usize; BUCKETS];
            for &(k, _) in &pairs {
                offsets[digit(k)] += 1;
            }
            let mut running = 0;
            for o in offsets.iter_mut() {
                let count = *o;
                *o = running;
                running += count;
            }
            for &pair in &pairs {
                let d = digit(pair.0);
                scratch[offsets[d]] = pair;
                offsets[d] += 1;
            }
            std::mem::swap(&mut pairs, &mut scratch);
        }
        for ((k, o), &(key, index)) in keys.iter_mut().zip(order.iter_mut()).zip(&pairs) {
            *k = key;
            *o = index;
        }
        debug_assert!(keys.is_sorted());
        true
    }

    /// Like [`KeySorter::sort`] (same `keys` and `order` afterwards), for
    /// keys of which only those at the ascending, distinct indices `moved`
    /// may be out of place: the others must be in non-decreasing order, as
    /// when they kept the key of the last sort. Returns `None`, leaving
    /// `keys` as they were, when they are not; else whether the order
    /// changed.
    ///
    /// The moved keys are radix sorted by themselves, then merged from the
    /// back with the compacted rest. Both runs are ordered by (key, index)
    /// and so is the merge: the result is exactly the stable sort's. The
    /// rest is handled a run (the keys between two moved ones) at a time,
    /// with slice checks and copies rather than a branch per key: about
    /// three passes over `keys` plus a sort of the moved ones and a search
    /// per moved key.
    pub fn sort_moved(
        &mut self,
        keys: &mut [K],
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
        let mut last = K::ZERO;
        for run in runs() {
            let run = &keys[run];
            if run[0] < last || !run.windows(2).all(|w| w[0] <= w[1]) {
                return None;
            }
            last = run[run.len() - 1];
        }
        let mut moved_keys = std::mem::take(&mut self.moved_keys);
        moved_keys.clear();
        moved_keys.extend(moved.iter().map(|&m| keys[m as usize]));
        let mut moved_order = std::mem::take(&mut self.moved_order);
        self.sort(&mut moved_keys, &mut moved_order);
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
            let below = first_greater(&keys[..a], &order[..a], (key, index));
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
        self.moved_order = moved_order;
        Some(changed)
    }

    /// Bytes held by the scratch buffers.
    pub fn allocated_bytes(&self) -> usize {
        self.moved_keys.capacity() * size_of::<K>() + self.moved_order.capacity() * size_of::<u32>()
    }
}

/// The first position in `keys`/`order` (sorted by (key, index)) whose
/// pair is greater than `pair`, searched from the end by doubling steps and
/// then bisection: the moved keys are merged from the back, so the answer
/// is usually near the end.
fn first_greater<K: CellKey>(keys: &[K], order: &[u32], pair: (K, u32)) -> usize {
    let greater = |i: usize| (keys[i], order[i]) > pair;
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

    fn check<K: CellKey>(keys: Vec<K>) {
        let mut sorted = keys.clone();
        let mut order = Vec::new();
        KeySorter::default().sort(&mut sorted, &mut order);
        let mut expected: Vec<(K, u32)> = keys.iter().copied().zip(0..).collect();
        expected.sort(); // (key, index): ties keep their original order
        assert_eq!(sorted, expected.iter().map(|p| p.0).collect::<Vec<_>>());
        assert_eq!(order, expected.iter().map(|p| p.1).collect::<Vec<_>>());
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

    #[test]
    fn sorting_moved_wide_keys_matches_the_full_sort() {
        let mut rng = SplitMix64::new(0x2545_f491_4f6c_dd1d);
        let mut next = || rng.next_u64();
        let mut sorter = KeySorter::<u128>::default();
        for round in 0..30 {
            let n = 1 + (next() % 3000) as usize;
            let shift = (round * 4) % 120;
            let mut old: Vec<u128> = (0..n).map(|_| ((next() % 64) as u128) << shift).collect();
            old.sort();
            let mut keys = old.clone();
            let mut moved = Vec::new();
            for (i, k) in keys.iter_mut().enumerate() {
                if next() % 8 == 0 {
                    *k = ((next() % 64) as u128) << shift;
                    moved.push(i as u32);
                }
            }
            let (mut expected, mut expected_order) = (keys.clone(), Vec::new());
            let changed = KeySorter::default().sort(&mut expected, &mut expected_order);
            let mut order = Vec::new();
            assert_eq!(
                sorter.sort_moved(&mut keys, &moved, &mut order),
                Some(changed)
            );
            assert_eq!(keys, expected);
            assert_eq!(order, expected_order);
        }
    }

    #[test]
    fn sorting_the_moved_keys_matches_the_full_sort() {
        let mut rng = SplitMix64::new(0x9e37_79b9_7f4a_7c15);
        let mut next = || rng.next_u64();
        let mut sorter = KeySorter::<u64>::default();
        for round in 0..50 {
            let n = 1 + (next() % 3000) as usize;
            let mut old: Vec<u64> = (0..n).map(|_| (next() % 64) << (round % 40)).collect();
            old.sort();
            let mut keys = old.clone();
            let mut moved = Vec::new();
            for (i, k) in keys.iter_mut().enumerate() {
                if next() % 8 == 0 {
                    *k = (next() % 64) << (round % 40);
                    if *k != old[i] || next() % 2 == 0 {
                        moved.push(i as u32);
                    }
                }
            }
            let (mut expected, mut expected_order) = (keys.clone(), Vec::new());
            let changed = KeySorter::default().sort(&mut expected, &mut expected_order);
            let mut order = Vec::new();
            // Listing more indices than changed is allowed; fewer is caught.
            let got = sorter.sort_moved(&mut keys, &moved, &mut order);
            assert_eq!(got, Some(changed));
            assert_eq!(keys, expected);
            assert_eq!(order, expected_order);
        }
        let mut keys = vec![1, 5, 2, 9];
        let mut order = Vec::new();
        assert_eq!(sorter.sort_moved(&mut keys, &[], &mut order), None);
        assert_eq!(keys, [1, 5, 2, 9]);
        assert_eq!(sorter.sort_moved(&mut keys, &[1], &mut order), Some(true));
        assert_eq!((keys, order), (vec![1, 2, 5, 9], vec![0, 2, 1, 3]));
    }

    #[test]
    fn the_search_from_the_back_finds_the_first_greater_pair() {
        let keys = [1u64, 3, 3, 3, 7, 7, 9];
        let order = [4u32, 0, 2, 5, 1, 3, 6];
        for key in 0..11 {
            for index in 0..8 {
                let pair = (key, index);
                let expected = (0..keys.len())
                    .find(|&i| (keys[i], order[i]) > pair)
                    .unwrap_or(keys.len());
                assert_eq!(first_greater(&keys, &order, pair), expected, "{pair:?}");
                for len in 0..keys.len() {
                    let expected = expected.min(len);
                    assert_eq!(first_greater(&keys[..len], &order[..len], pair), expected);
                }
            }
        }
    }

    #[test]
    fn sorted_input_is_left_alone() {
        let mut keys = vec![1u64, 2, 2, 9];
        let mut order = Vec::new();
        assert!(!KeySorter::default().sort(&mut keys, &mut order));
        assert_eq!(order, [0, 1, 2, 3]);
    }

    #[test]
    fn empty_and_single_inputs_sort() {
        check::<u64>(vec![]);
        check::<u64>(vec![42]);
        check(vec![u64::MAX >> 1, 0]);
    }
}
