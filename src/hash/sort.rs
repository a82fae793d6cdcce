//! Consumes one Morton key per particle and produces the stable permutation
//! that sorts the particles by key (an LSD radix sort), so that the particles
//! of a cell become contiguous.

/// Reusable buffers of the radix sort, so that a step allocates nothing.
#[derive(Clone, Debug, Default)]
pub struct KeySorter {
    pairs: Vec<(u64, u32)>,
    scratch: Vec<(u64, u32)>,
}

/// Bits of one radix digit.
const DIGIT_BITS: u32 = 8;
const BUCKETS: usize = 1 << DIGIT_BITS;

impl KeySorter {
    /// Sorts `keys` in place, stably, and writes into `order` the index each
    /// sorted key had before: afterwards `keys[i] == old_keys[order[i]]`.
    /// Returns `false` (and leaves `order` as the identity) when `keys` was
    /// already sorted.
    ///
    /// Digits (bytes) on which all keys agree are skipped, so a compact block
    /// of cells costs two or three passes, not eight.
    pub fn sort(&mut self, keys: &mut [u64], order: &mut Vec<u32>) -> bool {
        let n = keys.len();
        assert!(n <= u32::MAX as usize, "at most 2^32 - 1 particles");
        order.clear();
        order.extend(0..n as u32);
        if keys.is_sorted() {
            return false;
        }
        let (all_or, all_and) = keys
            .iter()
            .fold((0u64, u64::MAX), |(o, a), &k| (o | k, a & k));
        let varying = all_or ^ all_and;

        self.pairs.clear();
        self.pairs.extend(keys.iter().copied().zip(0..n as u32));
        self.scratch.resize(n, (0, 0));
        for pass in 0..(64 / DIGIT_BITS) {
            let shift = pass * DIGIT_BITS;
            if (varying >> shift) & (BUCKETS as u64 - 1) == 0 {
                continue;
            }
            let digit = |k: u64| ((k >> shift) as usize) & (BUCKETS - 1);
            let mut offsets = [0usize; BUCKETS];
            for &(k, _) in &self.pairs {
                offsets[digit(k)] += 1;
            }
            let mut running = 0;
            for o in offsets.iter_mut() {
                let count = *o;
                *o = running;
                running += count;
            }
            for &pair in &self.pairs {
                let d = digit(pair.0);
                self.scratch[offsets[d]] = pair;
                offsets[d] += 1;
            }
            std::mem::swap(&mut self.pairs, &mut self.scratch);
        }
        for ((k, o), &(key, index)) in keys.iter_mut().zip(order.iter_mut()).zip(&self.pairs) {
            *k = key;
            *o = index;
        }
        debug_assert!(keys.is_sorted());
        true
    }

    /// Bytes held by the scratch buffers.
    pub fn allocated_bytes(&self) -> usize {
        (self.pairs.capacity() + self.scratch.capacity()) * std::mem::size_of::<(u64, u32)>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(keys: Vec<u64>) {
        let mut sorted = keys.clone();
        let mut order = Vec::new();
        KeySorter::default().sort(&mut sorted, &mut order);
        let mut expected: Vec<(u64, u32)> = keys.iter().copied().zip(0..).collect();
        expected.sort(); // (key, index): ties keep their original order
        assert_eq!(sorted, expected.iter().map(|p| p.0).collect::<Vec<_>>());
        assert_eq!(order, expected.iter().map(|p| p.1).collect::<Vec<_>>());
    }

    #[test]
    fn sort_is_stable_and_matches_the_standard_sort() {
        let mut x = 0x1234_5678_9abc_def0u64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        check((0..5000).map(|_| next() >> 1).collect());
        check((0..5000).map(|_| next() % 17).collect());
        check((0..5000).map(|_| (next() % 5) << 40 | 7).collect());
    }

    #[test]
    fn sorted_input_is_left_alone() {
        let mut keys = vec![1, 2, 2, 9];
        let mut order = Vec::new();
        assert!(!KeySorter::default().sort(&mut keys, &mut order));
        assert_eq!(order, [0, 1, 2, 3]);
    }

    #[test]
    fn empty_and_single_inputs_sort() {
        check(vec![]);
        check(vec![42]);
        check(vec![u64::MAX >> 1, 0]);
    }
}
