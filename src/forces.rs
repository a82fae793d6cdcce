//! Consumes cell-sorted positions, velocities and densities and produces each
//! particle's acceleration by the course model's combined pressure and
//! viscosity pair force, plus gravity.
//!
//! For a pair with `r = |x_i - x_j| < h`, `q = r / h`, `u = 1 - q`:
//! `w0 = 45 m / (pi h^5) * u / (rho_i rho_j)`,
//! `wp = w0 * k / 2 * (rho_i + rho_j - 2 rho0) * u / q`, `wv = -w0 mu`, and
//! `a_i += wp (x_i - x_j) + wv (v_i - v_j)`
//! (`../shared/reference/course-model.md`, "Acceleration").

use glam::{DVec3, Vec3};

use crate::kernel::CourseKernel;
use crate::neighbors::NeighborLists;

/// The parameters of the pair force.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CourseForce {
    /// Kernel constants.
    pub kernel: CourseKernel,
    /// Particle mass (kg).
    pub mass: f32,
    /// Reference density `rho0` (kg/m^3).
    pub rest_density: f32,
    /// Bulk modulus `k` (Pa).
    pub bulk_modulus: f32,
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

/// Writes the acceleration (m/s^2) of every particle into `acceleration`.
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
    let half_k = 0.5 * force.bulk_modulus;
    let two_rho0 = 2.0 * force.rest_density;
    let inv_h = 1.0 / h;
    neighbors.gather(acceleration, |i, list| {
        let xi = input.position[i];
        let vi = input.velocity[i];
        let rho_i = input.density[i];
        let mut a = force.gravity;
        for &j in list {
            let j = j as usize;
            let d = (xi - input.position[j]).as_vec3();
            let r2 = d.length_squared();
            let rho_j = input.density[j];
            let q = r2.sqrt() * inv_h;
            let u = 1.0 - q;
            let w0 = c0 * u / (rho_i * rho_j);
            if r2 > 0.0 {
                let wp = w0 * half_k * (rho_i + rho_j - two_rho0) * u / q;
                a += wp * d;
            }
            a += -force.viscosity * w0 * (vi - input.velocity[j]);
        }
        a
    });
}
