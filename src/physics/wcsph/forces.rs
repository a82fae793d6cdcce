//! Consumes cell-sorted positions, velocities, densities, neighbour lists
//! and the walls' mirror images and produces each particle's `wcsph`
//! acceleration: the momentum equation with artificial viscosity, the
//! walls' images as partners, and surface tension.

use glam::{DVec3, Mat3, Vec3};
use rayon::prelude::*;

use super::super::ForceInput;
use crate::boundary::Boundary;
use crate::kernel::Kernel;
use crate::neighbors::{NeighborLists, Neighbors};
use crate::tension::SurfaceTension;

/// The parameters of the `wcsph` momentum equation.
#[derive(Clone, Debug, PartialEq)]
pub struct WcsphForce<K: Kernel> {
    /// Kernel.
    pub kernel: K,
    /// Particle mass (kg).
    pub mass: f32,
    /// Reference density `rho0` (kg/m^3).
    pub rest_density: f32,
    /// Speed of sound `c0` (m/s).
    pub sound_speed: f32,
    /// Artificial viscosity coefficient `alpha`.
    pub alpha: f32,
    /// `1 / lambda`, the inverse of the kernel gradient's normalisation on
    /// the fill's lattice ([`Kernel::lattice_gradient`]): the pressure term
    /// is scaled by it, so a fluid at rest holds the pressure gradient
    /// `rho0 g` instead of one 5 % steeper (Wendland C2, `H = 2` spacings).
    pub pressure_scale: f32,
    /// Gravity (m/s^2).
    pub gravity: Vec3,
}

impl<K: Kernel> WcsphForce<K> {
    /// The Tait equation of state (Monaghan 1994, eq. 3.1; Becker &
    /// Teschner 2007, eq. 7): `p = B ((rho / rho0)^7 - 1)` with
    /// `B = rho0 c0^2 / 7`, clamped at 0: negative pressure would pull the
    /// under-dense particles of the free surface into clumps (tensile
    /// instability), so the free surface carries no tension.
    #[inline]
    pub fn pressure(&self, density: f32) -> f32 {
        let b = self.rest_density * self.sound_speed * self.sound_speed / 7.0;
        (b * ((density / self.rest_density).powi(7) - 1.0)).max(0.0)
    }

    /// `s p / rho^2`, a particle's share of the symmetric pressure term.
    #[inline]
    pub fn pressure_term(&self, density: f32) -> f32 {
        self.pressure_scale * self.pressure(density) / (density * density)
    }

    /// The pressure term `s p_b / rho^2` of a boundary point `b` (a mirror
    /// image or a solid's sample) that stands for the fluid of a particle
    /// of pressure term `term` and density `rho` carried to it: `p_b = p +
    /// rho g . (x_b - x)` (`head` = `g . (x_b - x)`, m^2/s^2), the pressure
    /// extrapolated with the hydrostatic head as Adami, Hu & Adams (2012,
    /// J. Comput. Phys. 231:7057, eq. 27) do for a wall particle, here from
    /// the one particle the point stands for (so the term does not depend
    /// on any sum, nor on its order), clamped at 0 as the equation of
    /// state is. Mirrored pressure alone (`p_b = p`) leaves the fluid next
    /// to a floor to carry its weight by compressing (a box top read 1.068
    /// `rho0 g d`, `tests/integration/solids.rs`).
    #[inline(always)]
    pub fn extrapolated_term(&self, term: f32, rho: f32, head: f32) -> f32 {
        (term + self.pressure_scale * head / rho).max(0.0)
    }

    /// The acceleration (m/s^2) of particle `i` from a partner `j` at
    /// offset `d = x_i - x_j` (m) of mass `m_j` (kg), with their
    /// [`WcsphForce::pressure_term`]s and densities and their relative
    /// velocity `v_i - v_j`: `-m_j (s p_i / rho_i^2 + s p_j / rho_j^2 +
    /// Pi_ij) grad_i W_ij`, the viscosity `Pi_ij` only where `viscous`.
    /// Zero at `r = 0` and beyond the support.
    #[inline(always)]
    pub fn pair(
        &self,
        (d, relative): (Vec3, Vec3),
        (term_i, term_j): (f32, f32),
        (rho_i, rho_j): (f32, f32),
        (mass_j, viscous): (f32, bool),
    ) -> Vec3 {
        let r2 = d.length_squared();
        if r2 == 0.0 || r2 >= self.kernel.radius_squared() {
            return Vec3::ZERO;
        }
        let mut term = term_i + term_j;
        let approach = relative.dot(d);
        if viscous && approach < 0.0 {
            let smoothing = 0.5 * self.kernel.support_radius();
            let mu = approach / (r2 + 0.01 * smoothing * smoothing);
            let coefficient = self.alpha * self.sound_speed * smoothing;
            term += coefficient * -mu / (0.5 * (rho_i + rho_j));
        }
        -(mass_j * term * self.kernel.gradient_factor(r2.sqrt())) * d
    }
}

/// Writes the `wcsph` acceleration (m/s^2) of every particle:
///
/// `a_i = g - sum_j m (s (p_i/rho_i^2 + p_j/rho_j^2) + Pi_ij) grad_i W_ij + a_wall`
///
/// - the symmetric, momentum-conserving pressure term (Monaghan 2005,
///   Rep. Prog. Phys. 68:1703, eq. 3.6), scaled by the lattice's gradient
///   normalisation `s = 1 / lambda` ([`WcsphForce::pressure_scale`]);
/// - Monaghan's artificial viscosity (Monaghan 1992, ARA&A 30:543, eq. 4.2,
///   without the `beta` term): `Pi_ij = -alpha c0 mu_ij / rho_ij` with
///   `mu_ij = h v_ij.x_ij / (r^2 + 0.01 h^2)` for approaching pairs
///   (`v_ij.x_ij < 0`), else 0; `h = H/2` the smoothing length and `rho_ij`
///   the mean density;
/// - the same pair terms with the mirror images of the neighbours (and of
///   the particle itself) across the walls near it (`walls.images`):
///   free-slip walls that hold the fluid by its own pressure, carried to
///   the image with its hydrostatic head
///   ([`WcsphForce::extrapolated_term`]).
///
/// Each pair's term is antisymmetric bit for bit (its operands commute), so
/// momentum is conserved to round-off of the sums.
///
/// With surface tension, each pair adds its cohesion and its surface stress
/// `m (S_i + S_j) . grad_i W_ij` from `stress_terms`, `S = Pi / rho^2`
/// ([`crate::tension::stress`]), and each wall near a particle its adhesion
/// ([`SurfaceTension`]); mirror images add none.
///
/// `pressure_terms` is scratch space for `s p_i / rho_i^2`, computed once
/// per particle before the pairs.
pub fn momentum<K: Kernel>(
    neighbors: &NeighborLists,
    input: &ForceInput<'_>,
    (force, walls): (&WcsphForce<K>, &impl Boundary),
    tension: Option<(&SurfaceTension, &[Mat3])>,
    pressure_terms: &mut Vec<f32>,
    acceleration: &mut [Vec3],
) {
    pressure_terms.resize(input.density.len(), 0.0);
    pressure_terms
        .par_iter_mut()
        .zip(input.density.par_iter())
        .with_min_len(4096)
        .for_each(|(t, &rho)| *t = force.pressure_term(rho));
    let terms = &pressure_terms[..];
    let (position, velocity, density) = (input.position, input.velocity, input.density);
    neighbors.gather(acceleration, |i, list| {
        let (xi, vi, rho_i, term_i) = (position[i], velocity[i], density[i], terms[i]);
        let partner = |xj: DVec3, vj: Vec3, (term_j, rho_j): (f32, f32)| {
            force.pair(
                ((xi - xj).as_vec3(), vi - vj),
                (term_i, term_j),
                (rho_i, rho_j),
                (force.mass, true),
            )
        };
        let mut a = force.gravity;
        for j in list {
            let j = j as usize;
            a += partner(position[j], velocity[j], (terms[j], density[j]));
        }
        for mirror in walls.images(xi).iter() {
            for j in list.into_iter().map(|j| j as usize).chain([i]) {
                let image = mirror.position(position[j]);
                let rho_j = density[j];
                let head = force.gravity.dot((image - position[j]).as_vec3());
                let term = force.extrapolated_term(terms[j], rho_j, head);
                a += partner(image, mirror.velocity(velocity[j]), (term, rho_j));
            }
        }
        if let Some((t, stress)) = tension {
            a = capillary(a, t, stress, force, position, (i, list));
        }
        a
    });
}

/// `a` (m/s^2) plus the capillary acceleration of particle `i` from its
/// neighbours `list`: each pair's cohesion and surface stress (none when
/// `stress` is empty), then the walls' adhesion. Without the stress the
/// sums run in the order of the pair cohesion's before the stress came, so
/// `tension_model = "pairwise"` gives that model's results bit for bit.
fn capillary<K: Kernel>(
    mut a: Vec3,
    tension: &SurfaceTension,
    stress: &[Mat3],
    force: &WcsphForce<K>,
    position: &[DVec3],
    (i, list): (usize, Neighbors<'_>),
) -> Vec3 {
    let kernel = &force.kernel;
    let xi = position[i];
    let si = stress.get(i).copied();
    for j in list {
        let j = j as usize;
        let d = (xi - position[j]).as_vec3();
        let r2 = d.length_squared();
        if r2 == 0.0 || r2 >= kernel.radius_squared() {
            continue;
        }
        let r = r2.sqrt();
        a += tension.cohesion(d, r2, r);
        if let Some(si) = si {
            a += (force.mass * kernel.gradient_factor(r)) * ((si + stress[j]) * d);
        }
    }
    a + tension.walls(xi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::WendlandKernel;

    fn force() -> WcsphForce<WendlandKernel> {
        WcsphForce {
            kernel: WendlandKernel::new(0.02),
            mass: 1e-3,
            rest_density: 1000.0,
            sound_speed: 20.0,
            alpha: 0.05,
            pressure_scale: 1.05,
            gravity: Vec3::new(0.0, -9.8, 0.0),
        }
    }

    #[test]
    fn a_boundary_point_below_the_fluid_carries_its_pressure_plus_the_head() {
        let f = force();
        let rho = 1001.0;
        let term = f.pressure_term(rho);
        // A point 1 cm below the particle: p_b = p + rho g 0.01.
        let head = f.gravity.dot(Vec3::new(0.0, -0.01, 0.0));
        let p_b = f.pressure(rho) + rho * 9.8 * 0.01;
        let expected = f.pressure_scale * p_b / (rho * rho);
        let got = f.extrapolated_term(term, rho, head);
        assert!(
            (got - expected).abs() < 1e-6 * expected,
            "{got} vs {expected}"
        );
    }

    #[test]
    fn a_boundary_point_above_a_free_surface_particle_carries_no_tension() {
        let f = force();
        // At rest density the pressure is 0; a point above gets none either.
        let head = f.gravity.dot(Vec3::new(0.0, 0.01, 0.0));
        assert_eq!(
            f.extrapolated_term(f.pressure_term(1000.0), 1000.0, head),
            0.0
        );
        // Sideways the head is 0 and the point mirrors the pressure.
        let term = f.pressure_term(1002.0);
        assert_eq!(f.extrapolated_term(term, 1002.0, 0.0), term);
    }
}
