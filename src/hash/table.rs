//! Consumes the sorted runs of equal cell keys and produces an open-addressed
//! table that maps each occupied cell's Morton key (either width,
//! [`CellKey`]) to its particle range.

use std::ops::Range;

use super::morton::{CellKey, fmix64};

/// Marks a free slot of a narrow table ([`CellKey::EMPTY`] for either
/// width). Morton keys never set bit 63 (see [`crate::hash::morton`]), so no
/// cell key equals it.
pub const EMPTY: u64 = u64::MAX;

/// The smallest capacity a table has, so that the shift of the Fibonacci
/// hash stays below 64 and an empty table still has free slots.
pub const MIN_CAPACITY: usize = 8;

/// The highest maximum load a scene may ask for: above it probe sequences of
/// linear probing grow without bound in practice.
pub const MAX_LOAD_LIMIT: f64 = 0.95;

/// One slot: a cell key and the half-open range `start..end` of the
/// cell-sorted particles that lie in that cell. 16 bytes with narrow keys,
/// 32 with wide ones (a `u128` is 16-byte aligned), so a probe reads one
/// slot from one cache line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(C)]
pub struct Slot<K: CellKey = u64> {
    /// Morton key of the cell, or [`CellKey::EMPTY`].
    pub key: K,
    /// Index of the cell's first particle.
    pub start: u32,
    /// One past the cell's last particle.
    pub end: u32,
}

impl<K: CellKey> Slot<K> {
    const FREE: Slot<K> = Slot {
        key: K::EMPTY,
        start: 0,
        end: 0,
    };
}

/// How a key picks its home slot.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum HashFunction {
    /// The low bits of the Morton key itself (what the course code's binning
    /// does): perfect for one dense block, poor when keys share low bits.
    Masked,
    /// Multiplicative (Fibonacci) hashing: the high bits of `key * 2^64/phi`
    /// (wide keys: of `key * 2^128/phi` modulo `2^128`, a 128-bit multiply,
    /// so that every bit of the key reaches the home slot).
    #[default]
    Fibonacci,
    /// The 64-bit finaliser of MurmurHash3 (`fmix64`), then masked (wide
    /// keys: of [`CellKey::fold`]).
    Murmur,
    /// ahash's `RandomState` with fixed seeds (so runs are reproducible),
    /// then masked.
    Ahash,
    /// The three-prime XOR hash of Teschner et al. (2003, "Optimized
    /// spatial hashing for collision detection of deformable objects",
    /// sec. 4.1) on the cell coordinates decoded from the Morton key:
    /// `(x 73856093 ^ y 19349663 ^ z 83492791) mod capacity`.
    Teschner,
}

/// The fixed seeds of [`HashFunction::Ahash`].
static AHASH: ahash::RandomState = ahash::RandomState::with_seeds(
    0x243f_6a88_85a3_08d3,
    0x1319_8a2e_0370_7344,
    0xa409_3822_299f_31d0,
    0x082e_fa98_ec4e_6c89,
);

impl HashFunction {
    /// Every variant, for sweeps.
    pub const ALL: [HashFunction; 5] = [
        HashFunction::Masked,
        HashFunction::Fibonacci,
        HashFunction::Murmur,
        HashFunction::Ahash,
        HashFunction::Teschner,
    ];

    /// The name a scene file uses.
    pub fn name(self) -> &'static str {
        match self {
            HashFunction::Masked => "masked",
            HashFunction::Fibonacci => "fibonacci",
            HashFunction::Murmur => "murmur",
            HashFunction::Ahash => "ahash",
            HashFunction::Teschner => "teschner",
        }
    }

    /// The home slot of `key` in a table of `2^bits` slots.
    #[inline]
    pub fn home<K: CellKey>(self, key: K, bits: u32) -> usize {
        debug_assert!((3..64).contains(&bits));
        let mask = (1u64 << bits) - 1;
        (match self {
            HashFunction::Masked => key.low_u64() & mask,
            HashFunction::Fibonacci => key.fibonacci(bits),
            HashFunction::Murmur => fmix64(key.fold()) & mask,
            HashFunction::Ahash => AHASH.hash_one(key) & mask,
            HashFunction::Teschner => {
                let c = key.decode();
                ((c.x as u64).wrapping_mul(73_856_093)
                    ^ (c.y as u64).wrapping_mul(19_349_663)
                    ^ (c.z as u64).wrapping_mul(83_492_791))
                    & mask
            }
        }) as usize
    }
}

/// How a probe moves on after its home slot is taken by another key.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Probing {
    /// Slot `home + i` at step `i`: neighbouring slots, best for the cache.
    #[default]
    Linear,
    /// Slot `home + i (i + 1) / 2` at step `i` (triangular numbers), which
    /// visits every slot of a power-of-two table exactly once.
    Quadratic,
}

impl Probing {
    /// The slot visited at step `i` (`0` is the home slot).
    #[inline]
    pub fn slot(self, home: usize, i: usize, mask: usize) -> usize {
        match self {
            Probing::Linear => (home + i) & mask,
            Probing::Quadratic => (home + i * (i + 1) / 2) & mask,
        }
    }
}

/// The default maximum load: with Fibonacci hashing and linear probing it
/// keeps the mean probes per miss under 2 on every shipped scene (at most
/// 1.69, `hash-profile` and `sparsph run --hash-stats`; at 0.5 the splash
/// reaches 2.43). The table's load then lies in (0.2, 0.4].
pub const DEFAULT_MAX_LOAD: f64 = 0.4;

/// The choices that shape a table.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
pub struct TableConfig {
    /// Home-slot function.
    pub hash: HashFunction,
    /// Probe sequence.
    pub probing: Probing,
    /// Largest `len / capacity` the table allows, in `(0, MAX_LOAD_LIMIT]`.
    pub max_load: f64,
}

impl Default for TableConfig {
    fn default() -> Self {
        TableConfig {
            hash: HashFunction::default(),
            probing: Probing::default(),
            max_load: DEFAULT_MAX_LOAD,
        }
    }
}

/// Open-addressed hash table of the occupied cells only.
///
/// Invariants (checked by `debug_assert!` in [`CellTable::insert`],
/// [`CellTable::find`] and [`CellTable::rebuild`]):
/// - `slots.len()` (the capacity) is a power of two, at least
///   [`MIN_CAPACITY`], and `mask == capacity - 1`, `bits == log2(capacity)`;
/// - a slot is free iff its key is [`EMPTY`]; `len` counts the other slots;
/// - `len <= max_load * capacity` with `max_load <= 0.95`, so at least one
///   slot is always free: a probe for a missing key meets a free slot and
///   stops, and a probe for a present key meets it first (keys are never
///   removed, so no tombstones exist). Both probe sequences visit every slot
///   of a power-of-two table, so neither can cycle without reaching one;
/// - each key is stored once; keys are Morton codes (`u64`: 21 bits per
///   axis, bias `2^20`, bit 63 clear; `u128`: 42 bits per axis, bias
///   `2^41`, bits 126 and 127 clear; see [`crate::hash::morton`]);
/// - capacity depends only on `len` and `max_load`, never on the extent of
///   the domain: memory follows the number of occupied cells, which is at most
///   the number of particles.
#[derive(Clone, Debug)]
pub struct CellTable<K: CellKey = u64> {
    slots: Vec<Slot<K>>,
    mask: usize,
    bits: u32,
    len: usize,
    config: TableConfig,
}

impl<K: CellKey> CellTable<K> {
    /// An empty table of [`MIN_CAPACITY`] slots.
    pub fn new(config: TableConfig) -> Self {
        assert!(
            config.max_load > 0.0 && config.max_load <= MAX_LOAD_LIMIT,
            "max_load {} outside (0, {MAX_LOAD_LIMIT}]",
            config.max_load
        );
        let mut table = CellTable {
            slots: Vec::new(),
            mask: 0,
            bits: 0,
            len: 0,
            config,
        };
        table.reset(MIN_CAPACITY);
        table
    }

    /// The capacity a table of `cells` occupied cells gets under `max_load`.
    pub fn capacity_for(cells: usize, max_load: f64) -> usize {
        let needed = (cells as f64 / max_load).ceil() as usize;
        needed.max(cells + 1).next_power_of_two().max(MIN_CAPACITY)
    }

    fn reset(&mut self, capacity: usize) {
        debug_assert!(capacity.is_power_of_two() && capacity >= MIN_CAPACITY);
        if self.slots.len() == capacity {
            self.slots.fill(Slot::FREE);
        } else {
            self.slots = vec![Slot::FREE; capacity];
        }
        self.mask = capacity - 1;
        self.bits = capacity.trailing_zeros();
        self.len = 0;
    }

    /// Empties the table, sizes it for `cells` entries and inserts them.
    /// Each item is `(key, start, end)`; keys must be distinct.
    pub fn rebuild(&mut self, cells: usize, entries: impl IntoIterator<Item = (K, u32, u32)>) {
        self.reset(Self::capacity_for(cells, self.config.max_load));
        for (key, start, end) in entries {
            self.insert(key, start..end);
        }
        debug_assert_eq!(self.len, cells, "rebuild was told {cells} cells");
        debug_assert!(self.len as f64 <= self.config.max_load * self.capacity() as f64);
    }

    /// Empties the table, gives it `capacity` slots (a power of two, at
    /// least [`MIN_CAPACITY`], with room for `cells` under `max_load`) and
    /// inserts the entries: for sweeps over the load factor.
    ///
    /// # Panics
    /// When `capacity` breaks those rules.
    pub fn rebuild_with_capacity(
        &mut self,
        capacity: usize,
        cells: usize,
        entries: impl IntoIterator<Item = (K, u32, u32)>,
    ) {
        assert!(
            capacity.is_power_of_two() && capacity >= MIN_CAPACITY,
            "capacity {capacity} is not a power of two of at least {MIN_CAPACITY}"
        );
        assert!(
            cells as f64 <= self.config.max_load * capacity as f64 && cells < capacity,
            "{cells} cells exceed the maximum load {} of {capacity} slots",
            self.config.max_load
        );
        self.reset(capacity);
        for (key, start, end) in entries {
            self.insert(key, start..end);
        }
        debug_assert_eq!(self.len, cells, "rebuild was told {cells} cells");
    }

    /// Inserts a key that is not yet present. Returns the number of slots
    /// probed (1 when the home slot was free).
    ///
    /// # Panics
    /// When the key is already present or the table has no room left under
    /// `max_load` (callers size it with [`CellTable::rebuild`]).
    pub fn insert(&mut self, key: K, range: Range<u32>) -> usize {
        debug_assert_ne!(key, K::EMPTY, "EMPTY is not a key");
        debug_assert!(
            key >> (3 * K::BITS_PER_AXIS) == K::ZERO,
            "Morton keys never set the bits above 3 per axis"
        );
        assert!(
            self.len < self.mask,
            "table full: {} of {} slots",
            self.len,
            self.capacity()
        );
        let home = self.config.hash.home(key, self.bits);
        for i in 0..=self.mask {
            let s = self.config.probing.slot(home, i, self.mask);
            let slot = &mut self.slots[s];
            if slot.key == K::EMPTY {
                *slot = Slot {
                    key,
                    start: range.start,
                    end: range.end,
                };
                self.len += 1;
                return i + 1;
            }
            assert_ne!(slot.key, key, "key {key:?} inserted twice");
        }
        unreachable!("a table with a free slot always has room: the probe visits every slot")
    }

    /// The particle range of the cell `key`, or `None` when it holds no
    /// particle.
    #[inline]
    pub fn find(&self, key: K) -> Option<Range<u32>> {
        debug_assert!(self.len < self.slots.len(), "a free slot ends every miss");
        let home = self.config.hash.home(key, self.bits);
        let mut i = 0;
        loop {
            let slot = &self.slots[self.config.probing.slot(home, i, self.mask)];
            if slot.key == key {
                return Some(slot.start..slot.end);
            }
            if slot.key == K::EMPTY {
                return None;
            }
            i += 1;
            debug_assert!(i <= self.mask, "probe visited every slot");
        }
    }

    /// Like [`CellTable::find`], and also the number of slots it read.
    pub fn find_counting(&self, key: K) -> (Option<Range<u32>>, usize) {
        let home = self.config.hash.home(key, self.bits);
        let mut i = 0;
        loop {
            let slot = &self.slots[self.config.probing.slot(home, i, self.mask)];
            if slot.key == key {
                return (Some(slot.start..slot.end), i + 1);
            }
            if slot.key == K::EMPTY {
                return (None, i + 1);
            }
            i += 1;
        }
    }

    /// Every slot, free ones included, for read-only scans.
    pub fn slots(&self) -> &[Slot<K>] {
        &self.slots
    }

    /// The home slot of `key` in this table.
    pub fn home(&self, key: K) -> usize {
        self.config.hash.home(key, self.bits)
    }

    /// Number of occupied cells stored.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when no cell is stored.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Number of slots, a power of two.
    pub fn capacity(&self) -> usize {
        self.slots.len()
    }

    /// `len / capacity`.
    pub fn load(&self) -> f64 {
        self.len as f64 / self.capacity() as f64
    }

    /// The configuration the table was built with.
    pub fn config(&self) -> TableConfig {
        self.config
    }

    /// Bytes of the slot array.
    pub fn allocated_bytes(&self) -> usize {
        self.slots.capacity() * std::mem::size_of::<Slot<K>>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(hash: HashFunction, probing: Probing) -> CellTable {
        CellTable::new(TableConfig {
            hash,
            probing,
            max_load: 0.5,
        })
    }

    #[test]
    fn inserted_keys_are_found_with_their_ranges() {
        let mut t = CellTable::new(TableConfig::default());
        let keys: Vec<u64> = (0..100).map(|k| k * 7919 + 3).collect();
        t.rebuild(
            keys.len(),
            keys.iter()
                .enumerate()
                .map(|(i, &k)| (k, i as u32 * 2, i as u32 * 2 + 2)),
        );
        for (i, &k) in keys.iter().enumerate() {
            assert_eq!(t.find(k), Some(i as u32 * 2..i as u32 * 2 + 2));
        }
        assert_eq!(t.find(5), None);
        assert_eq!(t.len(), 100);
        assert_eq!(t.capacity(), 256);
    }

    #[test]
    fn empty_table_finds_nothing_and_keeps_min_capacity() {
        let mut t = CellTable::<u64>::new(TableConfig::default());
        t.rebuild(0, std::iter::empty());
        assert_eq!(t.capacity(), MIN_CAPACITY);
        assert!(t.is_empty());
        for k in [0, 1, 12345, (1 << 63) - 1] {
            assert_eq!(t.find(k), None);
        }
    }

    #[test]
    fn one_cell_is_found_and_its_neighbours_are_not() {
        let mut t = CellTable::<u64>::new(TableConfig::default());
        t.rebuild(1, [(42, 0, 3)]);
        assert_eq!(t.find(42), Some(0..3));
        assert_eq!(t.find(41), None);
        assert_eq!(t.find(43), None);
    }

    #[test]
    fn table_finds_every_key_when_all_collide() {
        for probing in [Probing::Linear, Probing::Quadratic] {
            let mut t = table(HashFunction::Masked, probing);
            // 64 keys in a 128-slot table, all with home slot 5.
            let keys: Vec<u64> = (0..64).map(|k| 5 + 128 * k).collect();
            t.rebuild(64, keys.iter().map(|&k| (k, k as u32, k as u32 + 1)));
            assert_eq!(t.capacity(), 128);
            for (i, &k) in keys.iter().enumerate() {
                let (found, probes) = t.find_counting(k);
                assert_eq!(found, Some(k as u32..k as u32 + 1));
                assert_eq!(probes, i + 1, "the i-th colliding key sits i slots on");
            }
            let (missing, probes) = t.find_counting(5 + 128 * 64);
            assert_eq!(missing, None);
            assert_eq!(
                probes, 65,
                "a miss walks the whole cluster and one free slot"
            );
        }
    }

    #[test]
    fn linear_probe_wraps_around_the_end_of_the_table() {
        let mut t = CellTable::new(TableConfig {
            hash: HashFunction::Masked,
            probing: Probing::Linear,
            max_load: 0.25,
        });
        // Home slots 14 and 15 of 16 slots, four keys: two must wrap to 0, 1.
        let keys = [14u64, 30, 15, 31];
        t.rebuild(4, keys.iter().map(|&k| (k, 0, k as u32)));
        assert_eq!(t.capacity(), 16);
        let slot_of = |k: u64| t.slots().iter().position(|s| s.key == k).unwrap();
        assert_eq!(
            [slot_of(14), slot_of(30), slot_of(15), slot_of(31)],
            [14, 15, 0, 1]
        );
        for &k in &keys {
            assert_eq!(t.find(k), Some(0..k as u32));
        }
        assert_eq!(t.find_counting(46), (None, 5), "14, 15, 0, 1 taken; 2 free");
    }

    #[test]
    fn quadratic_probe_visits_every_slot_once() {
        for bits in 3..12 {
            let mask = (1usize << bits) - 1;
            let mut seen = vec![false; mask + 1];
            for i in 0..=mask {
                let s = Probing::Quadratic.slot(3, i, mask);
                assert!(!seen[s], "slot {s} visited twice");
                seen[s] = true;
            }
        }
    }

    #[test]
    fn table_holds_2_pow_20_cells() {
        for hash in HashFunction::ALL {
            let mut t = table(hash, Probing::Linear);
            let n = 1u64 << 20;
            // Morton keys of a 128^3 block minus the empty half: every other key.
            t.rebuild(n as usize, (0..n).map(|k| (2 * k, k as u32, k as u32 + 1)));
            assert_eq!(t.capacity(), 1 << 21);
            assert!(t.load() <= 0.5);
            for k in (0..n).step_by(997) {
                assert_eq!(t.find(2 * k), Some(k as u32..k as u32 + 1), "{hash:?}");
                assert_eq!(t.find(2 * k + 1), None, "{hash:?}");
            }
        }
    }

    #[test]
    fn wide_keys_are_found_with_every_hash_and_probing() {
        use crate::hash::morton::CellKey;
        use glam::I64Vec3;
        for hash in HashFunction::ALL {
            for probing in [Probing::Linear, Probing::Quadratic] {
                let mut t = CellTable::<u128>::new(TableConfig {
                    hash,
                    probing,
                    max_load: 0.5,
                });
                // A block of cells far beyond the narrow range, and its mirror.
                let far = I64Vec3::new(1 << 29, -(1 << 29), 5 << 26);
                let cells: Vec<I64Vec3> = (0..512)
                    .map(|n| I64Vec3::new(n % 8, (n / 8) % 8, n / 64))
                    .flat_map(|c| [far + c, -far - c])
                    .collect();
                let keys: Vec<u128> = cells.iter().map(|&c| u128::encode_unchecked(c)).collect();
                t.rebuild(
                    keys.len(),
                    keys.iter()
                        .enumerate()
                        .map(|(i, &k)| (k, i as u32, i as u32 + 1)),
                );
                assert_eq!(size_of::<Slot<u128>>(), 32);
                for (i, &k) in keys.iter().enumerate() {
                    assert_eq!(t.find(k), Some(i as u32..i as u32 + 1), "{hash:?}");
                }
                let outside = u128::encode_unchecked(far + I64Vec3::splat(8));
                assert_eq!(t.find(outside), None, "{hash:?}");
            }
        }
    }

    #[test]
    fn capacity_follows_cells_and_max_load() {
        assert_eq!(CellTable::<u64>::capacity_for(0, 0.5), MIN_CAPACITY);
        assert_eq!(CellTable::<u64>::capacity_for(4, 0.5), 8);
        assert_eq!(CellTable::<u64>::capacity_for(5, 0.5), 16);
        assert_eq!(CellTable::<u64>::capacity_for(1000, 0.95), 2048);
        assert_eq!(CellTable::<u64>::capacity_for(1000, 0.1), 16384);
    }

    #[test]
    #[should_panic(expected = "inserted twice")]
    fn inserting_a_key_twice_panics() {
        let mut t = CellTable::<u64>::new(TableConfig::default());
        t.insert(9, 0..1);
        t.insert(9, 1..2);
    }

    #[test]
    fn every_hash_spreads_keys_inside_the_table() {
        for hash in HashFunction::ALL {
            for bits in 3..30 {
                for key in [0u64, 1, 12345, (1 << 63) - 1] {
                    assert!(hash.home(key, bits) < (1 << bits));
                }
                for key in [0u128, 1, 1 << 64, (1 << 126) - 1] {
                    assert!(hash.home(key, bits) < (1 << bits));
                }
            }
        }
    }
}
