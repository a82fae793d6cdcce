//! Consumes cell-sorted positions, velocities, densities and neighbour lists
//! and produces each particle's acceleration: the course model's combined
//! pressure and viscosity pair force, or the `wcsph` momentum equation
//! ([`wcsph`]), plus gravity.
//!
//! Course model: for a pair with `r = |x_i - x_j| < h`, `q = r / h`, `u = 1 - q`:
//! `w0 = 45 m / (pi h^5) * u / (rho_i rho_j)`,
//! `wp = w0 * k / 2 * (rho_i + rho_j - 2 rho0) * u / q`, `wv = -w0 mu`, and
//! `a_i += wp (x_i - x_j) + wv (v_i - v_j)`
//! (`docs/course-model.md`, "Acceleration").

use glam::{DVec3, Mat3, Vec3};
use rayon::prelude::*;

use crate::kernel::{CourseKernel, WendlandKernel};
use crate::neighbors::{MirrorImages, NeighborLists, Neighbors};
use crate::scene::Plane;
use crate::tension::SurfaceTension;

/// The parameters of the pair force.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CourseForce {
    /// Kernel constants.
    pub kernel: CourseKernel,
    /// Particle mass (kg).
    pub mass: f32,
    /// Reference density `rho0` (kg/m^3).
    pub rest_density: f32,
    /// Stiffness `k` (m^2/s^2) of `p = k (rho - rho0)`.
    pub stiffness: f32,
    /// Viscosity `mu`.
    pub viscosity: f32,
    /// Gravity (m/s^2).
    pub gravity: Vec3,
}

/// The state the force reads, all in cell order.
pub struct ForceInput<'a> {
    /// Positions (m).
    pub position: &'a [DVec3],
    /// Velocities (m/s).
    pub velocity: &'a [Vec3],
    /// Densities (kg/m^3).
    pub density: &'a [f32],
}

/// Writes the course acceleration (m/s^2) of every particle into
/// `acceleration`.
///
/// Each particle gathers `f_ij` over all its neighbours, so every pair is
/// evaluated from both sides; the expression is written so that
/// `f_ji == -f_ij` exactly (products and sums of the pair's values
/// commute), which keeps momentum conserved to round-off of the sums.
/// Coincident particles (`r = 0`) have no pressure direction: the pressure
/// term (`u / q` diverges) is skipped and the viscous term kept, so no NaN
/// arises.
pub fn compute(
    neighbors: &NeighborLists,
    input: &ForceInput<'_>,
    force: &CourseForce,
    acceleration: &mut [Vec3],
) {
    let h = force.kernel.support_radius;
    let c0 = force.mass * force.kernel.pair;
    let half_k = 0.5 * force.stiffness;
    let two_rho0 = 2.0 * force.rest_density;
    let inv_h = 1.0 / h;
    let h2 = force.kernel.radius_squared;
    // `f_ij` on `i` from `j`; `None` beyond `h` (only lists kept with a
    // skin hold such pairs).
    let pair = |(xi, vi, rho_i): &(DVec3, Vec3, f32), j: usize| {
        let d = (*xi - input.position[j]).as_vec3();
        let r2 = d.length_squared();
        if r2 >= h2 {
            return None;
        }
        let rho_j = input.density[j];
        let q = r2.sqrt() * inv_h;
        let u = 1.0 - q;
        let w0 = c0 * u / (rho_i * rho_j);
        let mut f = Vec3::ZERO;
        if r2 > 0.0 {
            let wp = w0 * half_k * (rho_i + rho_j - two_rho0) * u / q;
            f += wp * d;
        }
        Some(f + -force.viscosity * w0 * (*vi - input.velocity[j]))
    };
    let own = |i: usize| (input.position[i], input.velocity[i], input.density[i]);
    if neighbors.each_pair_once() {
        acceleration.par_iter_mut().for_each(|a| *a = force.gravity);
        neighbors.scatter(acceleration, own, |s, j| pair(s, j).map(|f| (f, -f)));
        return;
    }
    neighbors.gather(acceleration, |i, list| {
        let s = own(i);
        let mut a = force.gravity;
        for j in list {
            if let Some(f) = pair(&s, j as usize) {
                a += f;
            }
        }
        a
    });
}

/// The parameters of the `wcsph` momentum equation.
#[derive(Clone, Debug, PartialEq)]
pub struct WcsphForce {
    /// Kernel.
    pub kernel: WendlandKernel,
    /// Particle mass (kg).
    pub mass: f32,
    /// Reference density `rho0` (kg/m^3).
    pub rest_density: f32,
    /// Speed of sound `c0` (m/s).
    pub sound_speed: f32,
    /// Artificial viscosity coefficient `alpha`.
    pub alpha: f32,
    /// `1 / lambda`, the inverse of the kernel gradient's normalisation on
    /// the fill's lattice ([`WendlandKernel::lattice_gradient`]): the
    /// pressure term is scaled by it, so a fluid at rest holds the pressure
    /// gradient `rho0 g` instead of one 5 % steeper.
    pub pressure_scale: f32,
    /// Gravity (m/s^2).
    pub gravity: Vec3,
    /// Reflecting walls.
    pub walls: Vec<Plane>,
}

impl WcsphForce {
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
///   the particle itself) across the reflecting walls near it
///   ([`MirrorImages`]): free-slip walls that hold the fluid by its own
///   pressure.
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
pub fn wcsph(
    neighbors: &NeighborLists,
    input: &ForceInput<'_>,
    force: &WcsphForce,
    tension: Option<(&SurfaceTension, &[Mat3])>,
    pressure_terms: &mut Vec<f32>,
    acceleration: &mut [Vec3],
) {
    pressure_terms.resize(input.density.len(), 0.0);
    pressure_terms
        .par_iter_mut()
        .zip(input.density.par_iter())
        .with_min_len(4096)
        .for_each(|(t, &rho)| *t = force.pressure_scale * force.pressure(rho) / (rho * rho));
    let pressure_terms = &pressure_terms[..];
    let kernel = &force.kernel;
    let support = kernel.support_radius as f64;
    let smoothing = 0.5 * kernel.support_radius;
    let eta2 = 0.01 * smoothing * smoothing;
    let viscous = force.alpha * force.sound_speed * smoothing;
    let pair = |xi: DVec3, vi: Vec3, pi_over: f32, rho_i: f32, xj: DVec3, vj: Vec3, j: usize| {
        let d = (xi - xj).as_vec3();
        let r2 = d.length_squared();
        if r2 == 0.0 || r2 >= kernel.radius_squared {
            return Vec3::ZERO;
        }
        let rho_j = input.density[j];
        let mut term = pi_over + pressure_terms[j];
        let approach = (vi - vj).dot(d);
        if approach < 0.0 {
            let mu = approach / (r2 + eta2);
            term += viscous * -mu / (0.5 * (rho_i + rho_j));
        }
        -(force.mass * term * kernel.gradient_factor(r2.sqrt())) * d
    };
    neighbors.gather(acceleration, |i, list| {
        let xi = input.position[i];
        let vi = input.velocity[i];
        let rho_i = input.density[i];
        let pi_over = pressure_terms[i];
        let mut a = force.gravity;
        for j in list {
            let j = j as usize;
            a += pair(
                xi,
                vi,
                pi_over,
                rho_i,
                input.position[j],
                input.velocity[j],
                j,
            );
        }
        for mirror in MirrorImages::near(xi, &force.walls, support).iter() {
            for j in list.into_iter().map(|j| j as usize).chain([i]) {
                let xj = mirror.position(input.position[j]);
                let vj = mirror.velocity(input.velocity[j]);
                a += pair(xi, vi, pi_over, rho_i, xj, vj, j);
            }
        }
        if let Some((t, stress)) = tension {
            a = capillary(a, t, stress, force, input.position, (i, list));
        }
        a
    });
}

/// `a` (m/s^2) plus the capillary acceleration of particle `i` from its
/// neighbours `list`: each pair's cohesion and surface stress (none when
/// `stress` is empty), then the walls' adhesion. Without the stress the
/// sums run in the order of the pair cohesion's before the stress came, so
/// `tension_model = "pairwise"` gives that model's results bit for bit.
fn capillary(
    mut a: Vec3,
    tension: &SurfaceTension,
    stress: &[Mat3],
    force: &WcsphForce,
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
        if r2 == 0.0 || r2 >= kernel.radius_squared {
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
