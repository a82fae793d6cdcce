//! Consumes integer cell coordinates and produces their Morton (Z-order) key,
//! a `u64` that interleaves 21 bits per axis, and back.
//!
//! Layout: bit `3b` of the key is bit `b` of the biased x coordinate, bit
//! `3b + 1` of y, bit `3b + 2` of z, for `b` in `0..21`; bit 63 is always 0,
//! so no key equals [`crate::hash::table::EMPTY`]. A cell coordinate `c` is
//! stored biased as `c + BIAS`, which maps the signed range
//! `[MIN_CELL, MAX_CELL]` one-to-one onto `[0, 2^21)`: two different cells
//! inside that range never share a key, and cells outside it are refused by
//! [`encode`] rather than wrapped.

use glam::I64Vec3;

/// Bits of each cell coordinate in a key.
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
