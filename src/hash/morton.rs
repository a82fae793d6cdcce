//! Consumes integer cell coordinates and produces their Morton (Z-order)
//! key, and back: a `u64` that interleaves 21 bits per axis (the free
//! functions of this module), or a `u128` that interleaves 42; the
//! [`CellKey`] trait is what the hash, the sort, the table and the
//! neighbour search are generic over.
//!
//! Layout (both widths, `B` bits per axis): bit `3b` of the key is bit `b`
//! of the biased x coordinate, bit `3b + 1` of y, bit `3b + 2` of z, for `b`
//! in `0..B`; the bits above `3B` (bit 63 of a `u64`, bits 126 and 127 of a
//! `u128`) are always 0, so no key equals [`CellKey::EMPTY`] (all ones). A
//! cell coordinate `c` is stored biased as `c + 2^(B-1)`, which maps the
//! signed range `[MIN_CELL, MAX_CELL]` one-to-one onto `[0, 2^B)`: two
//! different cells inside that range never share a key, and cells outside
//! it are refused by [`encode`] rather than wrapped.
//!
//! The two widths order the cells of the narrow range alike: per axis, the
//! wide biased coordinate `c + 2^41` is the narrow one `c + 2^20` with its
//! top bit `t` (bit 20) moved to bit 41 and bits 20..41 set to `!t`, so the
//! interleaved bits above level 20 are the same function of the three top
//! bits in every key, and comparing two keys compares the same bits in the
//! same order. Sorting by either width gives the same particle order
//! (`narrow_and_wide_keys_sort_cells_alike`).

use std::fmt::Debug;
use std::hash::Hash;
use std::ops::{BitAnd, BitOr, BitXor, Not, Shr};

use glam::I64Vec3;

/// Bits of each cell coordinate in a narrow (`u64`) key.
pub const BITS_PER_AXIS: u32 = 21;
/// Added to a signed cell coordinate before interleaving.
pub const BIAS: i64 = 1 << (BITS_PER_AXIS - 1);
/// Smallest cell coordinate a key can hold.
pub const MIN_CELL: i64 = -BIAS;
/// Largest cell coordinate a key can hold.
pub const MAX_CELL: i64 = BIAS - 1;

/// Spreads the low 21 bits of `v` so that bit `b` lands on bit `3b`.
#[inline]
fn spread(v: u64) -> u64 {
    let mut x = v & 0x1f_ffff;
    x = (x | (x << 32)) & 0x001f_0000_0000_ffff;
    x = (x | (x << 16)) & 0x001f_0000_ff00_00ff;
    x = (x | (x << 8)) & 0x100f_00f0_0f00_f00f;
    x = (x | (x << 4)) & 0x10c3_0c30_c30c_30c3;
    x = (x | (x << 2)) & 0x1249_2492_4924_9249;
    x
}

/// Inverse of [`spread`]: gathers bits `3b` into bit `b`.
#[inline]
fn compact(v: u64) -> u64 {
    let mut x = v & 0x1249_2492_4924_9249;
    x = (x | (x >> 2)) & 0x10c3_0c30_c30c_30c3;
    x = (x | (x >> 4)) & 0x100f_00f0_0f00_f00f;
    x = (x | (x >> 8)) & 0x001f_0000_ff00_00ff;
    x = (x | (x >> 16)) & 0x001f_0000_0000_ffff;
    x = (x | (x >> 32)) & 0x1f_ffff;
    x
}

/// True when every component of `cell` lies in `[MIN_CELL, MAX_CELL]`.
#[inline]
pub fn in_range(cell: I64Vec3) -> bool {
    cell.cmpge(I64Vec3::splat(MIN_CELL)).all() && cell.cmple(I64Vec3::splat(MAX_CELL)).all()
}

/// The key of `cell`, or `None` when a coordinate is outside the Morton range.
#[inline]
pub fn encode(cell: I64Vec3) -> Option<u64> {
    in_range(cell).then(|| encode_unchecked(cell))
}

/// The key of `cell`, which the caller guarantees is [`in_range`]
/// (checked in debug builds). Out of range it would alias another cell.
#[inline]
pub fn encode_unchecked(cell: I64Vec3) -> u64 {
    debug_assert!(in_range(cell), "cell {cell} outside the Morton range");
    let b = cell + I64Vec3::splat(BIAS);
    spread(b.x as u64) | (spread(b.y as u64) << 1) | (spread(b.z as u64) << 2)
}

/// Bits of the key that hold the x coordinate; `y` and `z` are this mask
/// shifted by 1 and 2.
pub const X_BITS: u64 = 0x1249_2492_4924_9249 & ((1 << 63) - 1);

/// The key of the cell `offset` (each component -1, 0 or 1) away from the
/// cell of `key`, computed on the interleaved bits without decoding: a
/// masked add carries through the bits of one axis only. The caller
/// guarantees that the result lies in the Morton range (checked in debug
/// builds); past its border the coordinate would wrap around.
#[inline]
pub fn offset_unchecked(key: u64, offset: [i8; 3]) -> u64 {
    let mut k = key;
    for (axis, &o) in offset.iter().enumerate() {
        let m = X_BITS << axis;
        k = match o {
            1 => (((k | !m).wrapping_add(1)) & m) | (k & !m),
            -1 => (((k & m).wrapping_sub(1)) & m) | (k & !m),
            _ => k,
        };
    }
    debug_assert_eq!(
        decode(k),
        decode(key) + I64Vec3::new(offset[0] as i64, offset[1] as i64, offset[2] as i64)
    );
    k
}

/// The cell whose key is `key`.
#[inline]
pub fn decode(key: u64) -> I64Vec3 {
    debug_assert!(key >> 63 == 0, "bit 63 of a Morton key is never set");
    I64Vec3::new(
        compact(key) as i64,
        compact(key >> 1) as i64,
        compact(key >> 2) as i64,
    ) - I64Vec3::splat(BIAS)
}

/// How many bits a scene's cell keys have: chosen at load
/// ([`crate::scene::Scene::key`], `hash.key` in a scene file).
#[derive(
    Clone,
    Copy,
    Debug,
    PartialEq,
    Eq,
    Default,
    serde::Deserialize,
    serde::Serialize,
    clap::ValueEnum,
)]
pub enum KeyWidth {
    /// `u64` keys, 21 bits per axis: the default, and what every domain of
    /// up to `2^21 - 2` cells per axis gets.
    #[default]
    #[serde(rename = "64")]
    #[value(name = "64")]
    Narrow,
    /// `u128` keys, 42 bits per axis, for wider domains (up to
    /// [`crate::hash::WIDE_MAX_CELLS`] cells per axis).
    #[serde(rename = "128")]
    #[value(name = "128")]
    Wide,
}

/// A Morton cell key of one width (see the module's layout): what the
/// spatial hash, the radix sort, the cell table, the neighbour search and
/// the solids' sample table are generic over. Implemented for `u64`
/// (21 bits per axis) and `u128` (42).
pub trait CellKey:
    Copy
    + Ord
    + Hash
    + Debug
    + Default
    + Send
    + Sync
    + 'static
    + BitAnd<Output = Self>
    + BitOr<Output = Self>
    + BitXor<Output = Self>
    + Not<Output = Self>
    + Shr<u32, Output = Self>
{
    /// Which width this is.
    const WIDTH: KeyWidth;
    /// Bits of each cell coordinate.
    const BITS_PER_AXIS: u32;
    /// Smallest cell coordinate a key can hold, `-2^(BITS_PER_AXIS - 1)`.
    const MIN_CELL: i64;
    /// Largest cell coordinate a key can hold, `2^(BITS_PER_AXIS - 1) - 1`.
    const MAX_CELL: i64;
    /// All ones: marks a free slot (no key sets the bits above `3B`).
    const EMPTY: Self;
    /// Zero.
    const ZERO: Self;
    /// Bits of the type (64 or 128), for the radix sort's digits.
    const BITS: u32;

    /// The key of `cell`, which the caller guarantees lies in
    /// `[MIN_CELL, MAX_CELL]` per axis (checked in debug builds).
    fn encode_unchecked(cell: I64Vec3) -> Self;
    /// The cell whose key is `self`.
    fn decode(self) -> I64Vec3;
    /// The key of the cell `offset` (each component -1, 0 or 1) away, on
    /// the interleaved bits (see [`offset_unchecked`]).
    fn offset_unchecked(self, offset: [i8; 3]) -> Self;
    /// The low 64 bits (for the masked hash and the caches indexed by the
    /// low Morton bits, which are the same bits in both widths).
    fn low_u64(self) -> u64;
    /// The home slot by Fibonacci hashing in a table of `2^bits` slots:
    /// the top `bits` bits of the key times `2^W / phi` modulo `2^W`.
    fn fibonacci(self, bits: u32) -> u64;
    /// The key folded to 64 bits for the hashes defined on `u64`
    /// (MurmurHash3's finaliser): the key itself, or for `u128` the low
    /// half XOR the finaliser of the high half.
    fn fold(self) -> u64;

    /// True when every component of `cell` lies in `[MIN_CELL, MAX_CELL]`.
    #[inline]
    fn in_range(cell: I64Vec3) -> bool {
        cell.cmpge(I64Vec3::splat(Self::MIN_CELL)).all()
            && cell.cmple(I64Vec3::splat(Self::MAX_CELL)).all()
    }

    /// The key of `cell`, or `None` when a coordinate is outside the range.
    #[inline]
    fn encode(cell: I64Vec3) -> Option<Self> {
        Self::in_range(cell).then(|| Self::encode_unchecked(cell))
    }
}

impl CellKey for u64 {
    const WIDTH: KeyWidth = KeyWidth::Narrow;
    const BITS_PER_AXIS: u32 = BITS_PER_AXIS;
    const MIN_CELL: i64 = MIN_CELL;
    const MAX_CELL: i64 = MAX_CELL;
    const EMPTY: u64 = u64::MAX;
    const ZERO: u64 = 0;
    const BITS: u32 = 64;

    #[inline(always)]
    fn encode_unchecked(cell: I64Vec3) -> u64 {
        encode_unchecked(cell)
    }

    #[inline(always)]
    fn decode(self) -> I64Vec3 {
        decode(self)
    }

    #[inline(always)]
    fn offset_unchecked(self, offset: [i8; 3]) -> u64 {
        offset_unchecked(self, offset)
    }

    #[inline(always)]
    fn low_u64(self) -> u64 {
        self
    }

    #[inline(always)]
    fn fibonacci(self, bits: u32) -> u64 {
        self.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> (64 - bits)
    }

    #[inline(always)]
    fn fold(self) -> u64 {
        self
    }
}

/// Bits of each cell coordinate in a wide (`u128`) key.
pub const WIDE_BITS_PER_AXIS: u32 = 2 * BITS_PER_AXIS;
const WIDE_BIAS: i64 = 1 << (WIDE_BITS_PER_AXIS - 1);

/// The x bits of a wide key: those of a narrow key, and again 63 bits up.
const WIDE_X_BITS: u128 = X_BITS as u128 | (X_BITS as u128) << 63;

/// `2^128 / phi`, odd: the multiplier of 128-bit Fibonacci hashing.
const WIDE_GOLDEN: u128 = 0x9e37_79b9_7f4a_7c15_f39c_c060_5ced_c835;

/// MurmurHash3's 64-bit finaliser (`fmix64`).
#[inline]
pub fn fmix64(mut x: u64) -> u64 {
    x ^= x >> 33;
    x = x.wrapping_mul(0xff51_afd7_ed55_8ccd);
    x ^= x >> 33;
    x = x.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
    x ^= x >> 33;
    x
}

/// Spreads the low 42 bits of `v` so that bit `b` lands on bit `3b`: the
/// low 21 bits as in a narrow key, the high 21 bits 63 bits up.
#[inline]
fn spread_wide(v: u64) -> u128 {
    spread(v) as u128 | (spread(v >> BITS_PER_AXIS) as u128) << 63
}

/// Inverse of [`spread_wide`].
#[inline]
fn compact_wide(k: u128) -> u64 {
    compact(k as u64) | compact((k >> 63) as u64) << BITS_PER_AXIS
}

impl CellKey for u128 {
    const WIDTH: KeyWidth = KeyWidth::Wide;
    const BITS_PER_AXIS: u32 = WIDE_BITS_PER_AXIS;
    const MIN_CELL: i64 = -WIDE_BIAS;
    const MAX_CELL: i64 = WIDE_BIAS - 1;
    const EMPTY: u128 = u128::MAX;
    const ZERO: u128 = 0;
    const BITS: u32 = 128;

    #[inline]
    fn encode_unchecked(cell: I64Vec3) -> u128 {
        debug_assert!(
            <u128 as CellKey>::in_range(cell),
            "cell {cell} outside the wide Morton range"
        );
        let b = cell + I64Vec3::splat(WIDE_BIAS);
        spread_wide(b.x as u64) | (spread_wide(b.y as u64) << 1) | (spread_wide(b.z as u64) << 2)
    }

    #[inline]
    fn decode(self) -> I64Vec3 {
        debug_assert!(
            self >> 126 == 0,
            "bits 126 and 127 of a wide key are never set"
        );
        I64Vec3::new(
            compact_wide(self) as i64,
            compact_wide(self >> 1) as i64,
            compact_wide(self >> 2) as i64,
        ) - I64Vec3::splat(WIDE_BIAS)
    }

    #[inline]
    fn offset_unchecked(self, offset: [i8; 3]) -> u128 {
        let mut k = self;
        for (axis, &o) in offset.iter().enumerate() {
            let m = WIDE_X_BITS << axis;
            k = match o {
                1 => (((k | !m).wrapping_add(1)) & m) | (k & !m),
                -1 => (((k & m).wrapping_sub(1)) & m) | (k & !m),
                _ => k,
            };
        }
        debug_assert_eq!(
            k.decode(),
            self.decode() + I64Vec3::new(offset[0] as i64, offset[1] as i64, offset[2] as i64)
        );
        k
    }

    #[inline(always)]
    fn low_u64(self) -> u64 {
        self as u64
    }

    #[inline(always)]
    fn fibonacci(self, bits: u32) -> u64 {
        (self.wrapping_mul(WIDE_GOLDEN) >> (128 - bits)) as u64
    }

    #[inline(always)]
    fn fold(self) -> u64 {
        self as u64 ^ fmix64((self >> 64) as u64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encode_then_decode_returns_the_cell() {
        for cell in [
            I64Vec3::ZERO,
            I64Vec3::new(-1, 0, 1),
            I64Vec3::splat(MIN_CELL),
            I64Vec3::splat(MAX_CELL),
            I64Vec3::new(MAX_CELL, MIN_CELL, 12345),
            I64Vec3::new(-777_777, 999_999, -3),
        ] {
            assert_eq!(decode(encode(cell).unwrap()), cell);
        }
    }

    #[test]
    fn interleaving_puts_x_in_the_lowest_bit() {
        let origin = encode(I64Vec3::ZERO).unwrap();
        assert_eq!(encode(I64Vec3::new(1, 0, 0)).unwrap() ^ origin, 0b001);
        assert_eq!(encode(I64Vec3::new(0, 1, 0)).unwrap() ^ origin, 0b010);
        assert_eq!(encode(I64Vec3::new(0, 0, 1)).unwrap() ^ origin, 0b100);
    }

    #[test]
    fn keys_never_set_bit_63() {
        assert_eq!(encode(I64Vec3::splat(MAX_CELL)).unwrap(), (1u64 << 63) - 1);
    }

    #[test]
    fn cells_outside_the_range_are_refused() {
        assert_eq!(encode(I64Vec3::new(MAX_CELL + 1, 0, 0)), None);
        assert_eq!(encode(I64Vec3::new(0, MIN_CELL - 1, 0)), None);
        assert_eq!(encode(I64Vec3::new(0, 0, i64::MAX)), None);
    }

    #[test]
    fn offset_on_the_bits_matches_decode_add_encode() {
        for cell in [
            I64Vec3::ZERO,
            I64Vec3::new(-1, -1, -1),
            I64Vec3::new(7, -8, 1023),
            I64Vec3::splat(MIN_CELL + 1),
            I64Vec3::splat(MAX_CELL - 1),
        ] {
            let key = encode(cell).unwrap();
            for dz in -1..=1i8 {
                for dy in -1..=1i8 {
                    for dx in -1..=1i8 {
                        let moved = cell + I64Vec3::new(dx as i64, dy as i64, dz as i64);
                        assert_eq!(offset_unchecked(key, [dx, dy, dz]), encode(moved).unwrap());
                    }
                }
            }
        }
    }

    /// Cells near zero, at the narrow border and at both wide extremes.
    fn wide_cells() -> Vec<I64Vec3> {
        let (lo, hi) = (<u128 as CellKey>::MIN_CELL, <u128 as CellKey>::MAX_CELL);
        vec![
            I64Vec3::ZERO,
            I64Vec3::new(-1, 0, 1),
            I64Vec3::splat(MIN_CELL),
            I64Vec3::splat(MAX_CELL + 1),
            I64Vec3::new(1 << 30, -(1 << 30), (1 << 21) + 3),
            I64Vec3::splat(lo),
            I64Vec3::splat(hi),
            I64Vec3::new(hi, lo, -123_456_789_012),
        ]
    }

    #[test]
    fn wide_encode_then_decode_returns_the_cell_at_the_extremes() {
        for cell in wide_cells() {
            let key = <u128 as CellKey>::encode(cell).unwrap();
            assert_eq!(key.decode(), cell);
            assert_ne!(key, <u128 as CellKey>::EMPTY);
        }
        assert_eq!(
            <u128 as CellKey>::encode_unchecked(I64Vec3::splat(<u128 as CellKey>::MAX_CELL)),
            (1u128 << 126) - 1
        );
    }

    #[test]
    fn wide_cells_outside_the_range_are_refused() {
        let (lo, hi) = (<u128 as CellKey>::MIN_CELL, <u128 as CellKey>::MAX_CELL);
        assert_eq!(<u128 as CellKey>::encode(I64Vec3::new(hi + 1, 0, 0)), None);
        assert_eq!(<u128 as CellKey>::encode(I64Vec3::new(0, lo - 1, 0)), None);
        assert!(<u128 as CellKey>::encode(I64Vec3::new(MAX_CELL + 1, 0, 0)).is_some());
    }

    #[test]
    fn wide_offset_on_the_bits_matches_decode_add_encode() {
        let (lo, hi) = (<u128 as CellKey>::MIN_CELL, <u128 as CellKey>::MAX_CELL);
        let inner = I64Vec3::splat(1);
        let mut cells = wide_cells();
        cells.retain(|c| c.cmpgt(I64Vec3::splat(lo)).all() && c.cmplt(I64Vec3::splat(hi)).all());
        cells.extend([I64Vec3::splat(lo) + inner, I64Vec3::splat(hi) - inner]);
        // Carries across the seam between the two halves (bit 21 of an axis).
        cells.push(I64Vec3::splat((1 << 20) - 1));
        cells.push(I64Vec3::splat(-(1 << 20)));
        for cell in cells {
            let key = <u128 as CellKey>::encode_unchecked(cell);
            for dz in -1..=1i8 {
                for dy in -1..=1i8 {
                    for dx in -1..=1i8 {
                        let moved = cell + I64Vec3::new(dx as i64, dy as i64, dz as i64);
                        assert_eq!(
                            key.offset_unchecked([dx, dy, dz]),
                            <u128 as CellKey>::encode_unchecked(moved),
                            "{cell} + ({dx}, {dy}, {dz})"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn narrow_and_wide_keys_sort_cells_alike() {
        let mut rng = crate::random::SplitMix64::new(0x005e_ed0f_ce11);
        let mut cells: Vec<I64Vec3> = (0..20_000)
            .map(|i| {
                let r = |rng: &mut crate::random::SplitMix64| {
                    // Half near zero, half anywhere in the narrow range.
                    if i % 2 == 0 {
                        rng.below(64) as i64 - 32
                    } else {
                        rng.below(1 << BITS_PER_AXIS) as i64 + MIN_CELL
                    }
                };
                I64Vec3::new(r(&mut rng), r(&mut rng), r(&mut rng))
            })
            .collect();
        cells.extend([I64Vec3::splat(MIN_CELL), I64Vec3::splat(MAX_CELL)]);
        let mut narrow = cells.clone();
        narrow.sort_by_key(|&c| encode_unchecked(c));
        let mut wide = cells;
        wide.sort_by_key(|&c| <u128 as CellKey>::encode_unchecked(c));
        assert_eq!(narrow, wide);
    }

    #[test]
    fn both_widths_share_the_low_key_bits() {
        for cell in [
            I64Vec3::ZERO,
            I64Vec3::new(-5, 77, -1000),
            I64Vec3::splat(MAX_CELL),
        ] {
            let narrow = encode_unchecked(cell);
            let wide = <u128 as CellKey>::encode_unchecked(cell);
            assert_eq!(narrow & ((1 << 60) - 1), wide.low_u64() & ((1 << 60) - 1));
        }
    }

    #[test]
    fn neighbouring_cells_across_zero_get_distinct_keys() {
        let mut keys = Vec::new();
        for z in -2..=2 {
            for y in -2..=2 {
                for x in -2..=2 {
                    keys.push(encode(I64Vec3::new(x, y, z)).unwrap());
                }
            }
        }
        keys.sort_unstable();
        keys.dedup();
        assert_eq!(keys.len(), 125);
    }
}
