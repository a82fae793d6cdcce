//! Consumes integer cell coordinates and produces the alternative cell keys
//! that the hash profile compares with the Morton key: the Hilbert index
//! and the row-major linear index, both over the same biased 21-bit range
//! per axis as [`crate::hash::morton`]; and the Hilbert index over a cube
//! of any size up to `2^42` per axis, which a partition among processes
//! follows ([`crate::distributed`]).

use glam::I64Vec3;

use super::morton::{self, BIAS, BITS_PER_AXIS};

/// How a cell's coordinates become its key.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum KeyOrder {
    /// Bit-interleaved Z-order ([`morton::encode`]): the simulator's key.
    Morton,
    /// The Hilbert curve's index ([`hilbert`]).
    Hilbert,
    /// `x + 2^21 y + 2^42 z` ([`row_major`]).
    RowMajor,
}

impl KeyOrder {
    /// Every order, for sweeps.
    pub const ALL: [KeyOrder; 3] = [KeyOrder::Morton, KeyOrder::Hilbert, KeyOrder::RowMajor];

    /// A short name for tables and files.
    pub fn name(self) -> &'static str {
        match self {
            KeyOrder::Morton => "morton",
            KeyOrder::Hilbert => "hilbert",
            KeyOrder::RowMajor => "row_major",
        }
    }

    /// The key of `cell`, which must be [`morton::in_range`].
    pub fn key(self, cell: I64Vec3) -> u64 {
        match self {
            KeyOrder::Morton => morton::encode_unchecked(cell),
            KeyOrder::Hilbert => hilbert(cell),
            KeyOrder::RowMajor => row_major(cell),
        }
    }
}

/// The row-major index `x + 2^21 y + 2^42 z` of the biased coordinates of
/// `cell` (in the Morton range): bit 63 stays clear.
pub fn row_major(cell: I64Vec3) -> u64 {
    debug_assert!(morton::in_range(cell));
    let b = (cell + I64Vec3::splat(BIAS)).as_u64vec3();
    b.x | (b.y << BITS_PER_AXIS) | (b.z << (2 * BITS_PER_AXIS))
}

/// The index of `cell` (in the Morton range) along the 3-D Hilbert curve
/// over `2^21` cells per axis ([`hilbert_index`] of its biased
/// coordinates). Consecutive indices are face-adjacent cells.
pub fn hilbert(cell: I64Vec3) -> u64 {
    debug_assert!(morton::in_range(cell));
    let b = (cell + I64Vec3::splat(BIAS)).as_u64vec3();
    hilbert_index(b.to_array(), BITS_PER_AXIS) as u64
}

/// The index of the cell with coordinates `cell`, each in `[0, 2^bits)`
/// (`1 <= bits <= 42`), along the 3-D Hilbert curve over that cube, by
/// Skilling's transpose algorithm ("Programming the Hilbert curve", AIP
/// Conf. Proc. 707, 2004): the coordinates are transformed in place into
/// the transposed index (the rotations undone from the top bit down, then a
/// Gray code), whose bits are then interleaved, `x` most significant at each
/// level.
pub fn hilbert_index(cell: [u64; 3], bits: u32) -> u128 {
    debug_assert!((1..=42).contains(&bits));
    debug_assert!(
        cell.iter().all(|&c| c >> bits == 0),
        "{cell:?} beyond {bits} bits"
    );
    let mut x = cell;
    let top = 1u64 << (bits - 1);
    let mut q = top;
    while q > 1 {
        let p = q - 1;
        for i in 0..3 {
            if x[i] & q != 0 {
                x[0] ^= p;
            } else {
                let t = (x[0] ^ x[i]) & p;
                x[0] ^= t;
                x[i] ^= t;
            }
        }
        q >>= 1;
    }
    x[1] ^= x[0];
    x[2] ^= x[1];
    let mut t = 0;
    let mut q = top;
    while q > 1 {
        if x[2] & q != 0 {
            t ^= q - 1;
        }
        q >>= 1;
    }
    let mut index = 0u128;
    for b in (0..bits).rev() {
        for v in x {
            index = index << 1 | (((v ^ t) >> b) & 1) as u128;
        }
    }
    index
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An aligned block of 8^3 cells is one stretch of the Hilbert curve:
    /// its 512 indices are consecutive and each step moves to a face
    /// neighbour.
    #[test]
    fn hilbert_walks_an_aligned_block_through_face_neighbours() {
        let origin = I64Vec3::splat(-BIAS + 64);
        let mut cells: Vec<(u64, I64Vec3)> = Vec::new();
        for z in 0..8 {
            for y in 0..8 {
                for x in 0..8 {
                    let c = origin + I64Vec3::new(x, y, z);
                    cells.push((hilbert(c), c));
                }
            }
        }
        cells.sort_by_key(|c| c.0);
        for w in cells.windows(2) {
            assert_eq!(w[1].0, w[0].0 + 1, "indices of the block are consecutive");
            let step = (w[1].1 - w[0].1).abs();
            assert_eq!(step.element_sum(), 1, "{} -> {}", w[0].1, w[1].1);
        }
    }

    fn cube(bits: u32) -> Vec<[u64; 3]> {
        let n = 1u64 << bits;
        (0..n * n * n)
            .map(|i| [i % n, (i / n) % n, i / (n * n)])
            .collect()
    }

    #[test]
    fn hilbert_index_numbers_every_cell_of_small_cubes_once_through_face_neighbours() {
        for bits in 1..=4 {
            let mut cells = cube(bits);
            cells.sort_by_key(|&c| hilbert_index(c, bits));
            let indices: Vec<u128> = cells.iter().map(|&c| hilbert_index(c, bits)).collect();
            assert_eq!(
                indices,
                (0..1u128 << (3 * bits)).collect::<Vec<_>>(),
                "bits {bits}"
            );
            for pair in cells.windows(2) {
                let step: u64 = (0..3).map(|a| pair[0][a].abs_diff(pair[1][a])).sum();
                assert_eq!(step, 1, "bits {bits}: {:?} -> {:?}", pair[0], pair[1]);
            }
        }
    }

    #[test]
    fn wide_hilbert_index_reaches_the_top_bits() {
        let top = (1u64 << 42) - 1;
        let i = hilbert_index([top, top, top], 42);
        assert!(i >> 123 != 0 && i >> 126 == 0, "{i:#x}");
    }

    #[test]
    fn row_major_and_hilbert_keys_are_distinct_and_leave_bit_63_clear() {
        let corners = [
            I64Vec3::splat(morton::MIN_CELL),
            I64Vec3::splat(morton::MAX_CELL),
            I64Vec3::new(morton::MAX_CELL, morton::MIN_CELL, 0),
            I64Vec3::ZERO,
        ];
        for order in KeyOrder::ALL {
            let keys: Vec<u64> = corners.iter().map(|&c| order.key(c)).collect();
            for (i, k) in keys.iter().enumerate() {
                assert_eq!(k >> 63, 0, "{order:?}");
                assert!(!keys[..i].contains(k), "{order:?} aliases");
            }
        }
        assert_eq!(row_major(I64Vec3::new(1, 0, 0) - I64Vec3::splat(BIAS)), 1);
        assert_eq!(
            row_major(I64Vec3::new(0, 1, 0) - I64Vec3::splat(BIAS)),
            1 << 21
        );
    }
}
