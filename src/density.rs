//! Consumes cell-sorted positions and the spatial hash and produces each
//! particle's density by the poly6 sum of the course model:
//! `rho_i = m * 315 / (64 pi h^9) * sum_{j : r_ij < h} (h^2 - r_ij^2)^3`,
//! the particle itself included.

use glam::DVec3;

use crate::hash::SpatialHash;
use crate::kernel::CourseKernel;
use crate::neighbors::{gather, within};

/// Writes the density (kg/m^3) of every particle into `density`.
pub fn compute(
    hash: &SpatialHash,
    positions: &[DVec3],
    mass: f32,
    kernel: &CourseKernel,
    density: &mut [f32],
) {
    let scale = mass * kernel.poly6;
    let h2 = kernel.radius_squared;
    gather(hash, positions, density, |i, candidates| {
        let xi = positions[i];
        let mut sum = 0.0f32;
        for range in candidates {
            for &xj in &positions[range.start as usize..range.end as usize] {
                if let Some((_, r2)) = within(xi, xj, h2) {
                    let z = h2 - r2;
                    sum += z * z * z;
                }
            }
        }
        scale * sum
    });
}
