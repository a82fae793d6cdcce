//! Consumes the fluid's particles near the probes and produces each
//! probe's pressure: the Shepard mean over the fluid within the kernel's
//! support of `p_f + rho_f g . (x_probe - x_f)`, the fluid's pressure
//! carried to the probe with its hydrostatic head (Adami, Hu & Adams 2012,
//! J. Comput. Phys. 231:7057, eq. 27, as they extrapolate it to a wall
//! particle), or 0 where the probe is dry ([`DRY_VOLUME`]).
//!
//! Each particle contributes a [`Term`]; the terms are summed in
//! (probe, particle id) order, so the sum does not depend on the order the
//! particles are held in, the thread count or the ranks that held them.

use glam::DVec3;
use rayon::prelude::*;

use crate::io::wire::Wire;
use crate::kernel::Kernel;
use crate::sim::Simulation;

/// The kernel-weighted fluid volume `sum_f (m / rho_f) W(x_probe - x_f)`
/// below which a probe is dry and reads 0 (dimensionless: 1 deep inside
/// the fluid).
///
/// A sensor on a wet wall has half its kernel in the fluid (0.486 for
/// Wendland C2 at `H = 2` spacings over a lattice half-space, with the
/// volume `1 / sum_j W` the mass rule gives each particle), in a wet corner
/// of two walls a quarter (0.12), in the corner of three an eighth (0.06).
/// The threshold keeps a wet wall and a wet edge reading, and stays above
/// the 0.076 of one particle alone half a support from the sensor, so the
/// first drops of spray to reach a dry sensor do not read as the pressure
/// of a drop carried to the sensor with its hydrostatic head.
pub const DRY_VOLUME: f64 = 0.1;

/// One particle's share of one probe's reading.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Term {
    /// The probe's index in the scene's list.
    pub probe: u32,
    /// The particle's id.
    pub id: u32,
    /// `W(x_probe - x_f)` (m^-3).
    pub weight: f64,
    /// `(m / rho_f) W`, the particle's share of the wet volume.
    pub volume: f64,
    /// `W (p_f + rho_f g . (x_probe - x_f))` (Pa m^-3).
    pub weighted: f64,
}

impl Wire for Term {
    const BYTES: usize = 32;
    fn put(self, out: &mut Vec<u8>) {
        self.probe.put(out);
        self.id.put(out);
        self.weight.put(out);
        self.volume.put(out);
        self.weighted.put(out);
    }
    fn get(b: &[u8]) -> Self {
        Term {
            probe: u32::get(b),
            id: u32::get(&b[4..]),
            weight: f64::get(&b[8..]),
            volume: f64::get(&b[16..]),
            weighted: f64::get(&b[24..]),
        }
    }
}

/// The terms of the particles of `sim` within `kernel`'s support of each
/// of `probes` (m) under `gravity` (m/s^2), with each particle's pressure
/// from the model's equation of state, in no particular order. A rank
/// drops those of its copies (their owners send them).
pub fn terms<K: Kernel>(
    sim: &Simulation,
    kernel: &K,
    gravity: DVec3,
    probes: &[DVec3],
) -> Vec<Term> {
    if probes.is_empty() {
        return Vec::new();
    }
    let p = sim.particles();
    let (physics, mass) = (sim.physics(), sim.mass() as f64);
    let support = kernel.support_radius() as f64;
    p.position
        .par_iter()
        .zip(&p.density)
        .zip(&p.id)
        .flat_map_iter(|((&x, &rho), &id)| {
            probes.iter().enumerate().filter_map(move |(k, &probe)| {
                let r = probe - x;
                let d = r.length();
                if d >= support {
                    return None;
                }
                let w = kernel.value(d as f32) as f64;
                let rho = rho as f64;
                let pf = physics.pressure(rho as f32) as f64;
                Some(Term {
                    probe: k as u32,
                    id,
                    weight: w,
                    volume: mass / rho * w,
                    weighted: w * (pf + rho * gravity.dot(r)),
                })
            })
        })
        .collect()
}

/// Each of `probes` probes' pressure (Pa) from every process's `terms`:
/// sorted by (probe, id) and summed in that order; 0 for a probe whose wet
/// volume is below [`DRY_VOLUME`].
pub fn reduce(terms: &mut [Term], probes: usize) -> Vec<f64> {
    terms.sort_unstable_by_key(|t| (t.probe, t.id));
    let mut sums = vec![(0.0f64, 0.0f64, 0.0f64); probes];
    for t in terms.iter() {
        let s = &mut sums[t.probe as usize];
        s.0 += t.weight;
        s.1 += t.volume;
        s.2 += t.weighted;
    }
    sums.into_iter()
        .map(|(w, volume, weighted)| {
            if volume >= DRY_VOLUME && w > 0.0 {
                weighted / w
            } else {
                0.0
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::WendlandKernel;

    /// The wet volume a point at `offset` spacings from a half-space
    /// lattice of fluid sees (the fluid at `z < 0`, centres half a spacing
    /// inside), with `V = 1 / sum W` as the mass rule gives.
    fn half_space_volume(offset: f64) -> f64 {
        let s = 1.0;
        let k = WendlandKernel::new(2.0);
        let v = 1.0 / k.lattice_sum(s);
        let mut sum = 0.0;
        for i in -3..=3 {
            for j in -3..=3 {
                for l in 0..4 {
                    let x = DVec3::new(i as f64, j as f64, -(l as f64 + 0.5));
                    let d = (DVec3::new(0.0, 0.0, offset) - x).length();
                    if d < 2.0 {
                        sum += v * k.value(d as f32) as f64;
                    }
                }
            }
        }
        sum
    }

    #[test]
    fn a_probe_on_a_wet_wall_sees_about_half_its_kernel_in_fluid() {
        let wall = half_space_volume(0.0);
        println!("a wall's wet volume {wall}");
        assert!((0.4..0.6).contains(&wall), "{wall}");
        assert!(wall * 0.25 > DRY_VOLUME, "a three-wall corner reads wet");
        let k = WendlandKernel::new(2.0);
        let lone = k.value(1.0) as f64 / k.lattice_sum(1.0);
        println!("a lone particle's at H/2 {lone}");
        assert!(lone < DRY_VOLUME, "a lone particle at H/2: {lone}");
    }

    #[test]
    fn terms_sum_in_id_order_whatever_order_they_come_in() {
        let t = |id: u32, w: f64| Term {
            probe: 0,
            id,
            weight: w,
            volume: w,
            weighted: w * (1.0 + id as f64 * 1e-7),
        };
        let mut a: Vec<Term> = (0..100).map(|i| t(i, 0.1 + i as f64 * 1e-3)).collect();
        let mut b = a.clone();
        b.reverse();
        b.swap(3, 70);
        assert_eq!(
            reduce(&mut a, 1)[0].to_bits(),
            reduce(&mut b, 1)[0].to_bits()
        );
    }

    #[test]
    fn a_probe_with_too_little_fluid_reads_zero() {
        let mut terms = vec![Term {
            probe: 1,
            id: 4,
            weight: 1.0,
            volume: 0.5 * DRY_VOLUME,
            weighted: 5000.0,
        }];
        assert_eq!(reduce(&mut terms, 2), vec![0.0, 0.0]);
        terms[0].volume = DRY_VOLUME;
        assert_eq!(reduce(&mut terms, 2), vec![0.0, 5000.0]);
    }
}
