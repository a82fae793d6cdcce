//! Consumes a seed and produces a reproducible stream of pseudo-random
//! numbers: [`SplitMix64`], the one generator of the benchmarks' fixtures,
//! the tools' generated scenes and point sets, and the tests' random
//! inputs. The simulation itself draws no random numbers.

use glam::DVec3;

/// SplitMix64 (Steele, Lea & Flood 2014, "Fast splittable pseudorandom
/// number generators", OOPSLA), with the output finaliser of Stafford's
/// "Mix13" constants as in Vigna's reference `splitmix64.c`.
///
/// The state advances by the odd constant `0x9e37_79b9_7f4a_7c15` (the
/// golden ratio in 64 bits) and each output is the new state through a
/// bijective finaliser, so every seed, 0 included, starts a stream of period
/// `2^64` in which each 64-bit value occurs once. The same seed gives the
/// same numbers on every machine and thread count. Meant for fixtures and
/// tests, not for cryptography.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SplitMix64 {
    /// Advanced by [`GAMMA`] before each output.
    state: u64,
}

/// The increment of the state: `2^64 / phi`, rounded to odd.
const GAMMA: u64 = 0x9e37_79b9_7f4a_7c15;

impl SplitMix64 {
    /// The stream of `seed` (any value).
    pub const fn new(seed: u64) -> Self {
        SplitMix64 { state: seed }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GAMMA);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`: the top 53 bits of [`Self::next_u64`] over
    /// `2^53`, so every multiple of `2^-53` below 1 is equally likely.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in `[lo, hi)`: `lo + (hi - lo) u` with `u` from
    /// [`Self::next_f64`] (rounding can give `hi` itself when `hi - lo` is
    /// much smaller than `|lo|`).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }

    /// Uniform in `0..n` (`n > 0`), by Lemire's multiply-shift: the high
    /// word of `next_u64 * n`. Values are favoured by at most `n / 2^64`,
    /// far below anything a test can see.
    pub fn below(&mut self, n: u64) -> u64 {
        debug_assert!(n > 0, "below(0) has no value to return");
        ((self.next_u64() as u128 * n as u128) >> 64) as u64
    }

    /// A point uniform in the box `[min, max)`, its coordinates drawn in the
    /// order x, y, z.
    pub fn point_in(&mut self, min: DVec3, max: DVec3) -> DVec3 {
        let x = self.uniform(min.x, max.x);
        let y = self.uniform(min.y, max.y);
        let z = self.uniform(min.z, max.z);
        DVec3::new(x, y, z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The published reference outputs of SplitMix64: rand_xoshiro's test
    /// `reference` (produced with Vigna's `splitmix64.c`) and Rosetta Code's
    /// "Pseudo-random numbers/Splitmix64" task.
    #[test]
    fn streams_match_the_published_reference_outputs() {
        let mut rng = SplitMix64::new(1_477_776_061_723_855_037);
        let expected = [
            1_985_237_415_132_408_290,
            2_979_275_885_539_914_483,
            13_511_426_838_097_143_398,
            8_488_337_342_461_049_707,
            15_141_737_807_933_549_159,
        ];
        assert_eq!(expected.map(|_| rng.next_u64()), expected);
        let mut rng = SplitMix64::new(1_234_567);
        let expected = [
            6_457_827_717_110_365_317,
            3_203_168_211_198_807_973,
            9_817_491_932_198_370_423,
            4_593_380_528_125_082_431,
            16_408_922_859_458_223_821,
        ];
        assert_eq!(expected.map(|_| rng.next_u64()), expected);
    }

    /// 10^5 draws from `[0, 1)` stay in it, have the uniform mean 1/2
    /// (within 5 standard errors) and variance 1/12 (within 8), and fill
    /// 100 equal bins evenly: chi-square below its 99.9 % point for 99
    /// degrees of freedom, 148.2.
    #[test]
    fn unit_draws_are_uniform_in_zero_one() {
        let mut rng = SplitMix64::new(0);
        let n = 100_000;
        let mut bins = [0u32; 100];
        let (mut sum, mut sum_sq) = (0.0, 0.0);
        for _ in 0..n {
            let u = rng.next_f64();
            assert!((0.0..1.0).contains(&u), "{u}");
            sum += u;
            sum_sq += u * u;
            bins[(u * 100.0) as usize] += 1;
        }
        let mean = sum / n as f64;
        let variance = sum_sq / n as f64 - mean * mean;
        assert!(
            (mean - 0.5).abs() < 5.0 * (1.0 / 12.0 / n as f64).sqrt(),
            "{mean}"
        );
        assert!((variance - 1.0 / 12.0).abs() < 2e-3, "{variance}");
        let expected = n as f64 / 100.0;
        let chi2: f64 = bins
            .iter()
            .map(|&b| (b as f64 - expected).powi(2) / expected)
            .sum();
        assert!(chi2 < 148.2, "chi-square {chi2} over 100 bins");
    }

    #[test]
    fn ranges_hold_their_draws_and_reach_both_ends() {
        let mut rng = SplitMix64::new(42);
        let (mut low, mut high) = (false, false);
        for _ in 0..10_000 {
            let k = rng.below(7);
            assert!(k < 7);
            low |= k == 0;
            high |= k == 6;
            let x = rng.uniform(-2.0, 3.0);
            assert!((-2.0..3.0).contains(&x), "{x}");
            let p = rng.point_in(DVec3::new(0.0, -1.0, 5.0), DVec3::new(1.0, 0.0, 6.0));
            assert!(
                p.cmpge(DVec3::new(0.0, -1.0, 5.0)).all()
                    && p.cmplt(DVec3::new(1.0, 0.0, 6.0)).all()
            );
        }
        assert!(low && high, "below(7) never gave 0 or 6");
    }

    #[test]
    fn the_same_seed_gives_the_same_stream_and_another_seed_another() {
        let draw = |seed| {
            let mut rng = SplitMix64::new(seed);
            (0..8).map(|_| rng.next_u64()).collect::<Vec<_>>()
        };
        assert_eq!(draw(7), draw(7));
        assert_ne!(draw(7), draw(8));
    }
}
