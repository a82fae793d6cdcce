//! Consumes cell-sorted positions and their neighbour lists and produces
//! each particle's density by the poly6 sum of the course model:
//! `rho_i = m * 315 / (64 pi h^9) * sum_{j : r_ij < h} (h^2 - r_ij^2)^3`,
//! the particle itself included.

use glam::DVec3;

use crate::kernel::CourseKernel;
use crate::neighbors::NeighborLists;

/// Writes the density (kg/m^3) of every particle into `density`.
pub fn compute(
    neighbors: &NeighborLists,
    positions: &[DVec3],
    mass: f32,
    kernel: &CourseKernel,
    density: &mut [f32],
) {
    let scale = mass * kernel.poly6;
    let h2 = kernel.radius_squared;
    neighbors.gather(density, |i, list| {
        let xi = positions[i];
        // The self term, r = 0.
        let mut sum = h2 * h2 * h2;
        for &j in list {
            let r2 = (xi - positions[j as usize]).as_vec3().length_squared();
            let z = h2 - r2;
            sum += z * z * z;
        }
        scale * sum
    });
}
