//! Consumes cell-sorted positions and their neighbour lists and produces
//! each particle's density: the poly6 sum of the course model
//! (`rho_i = m * 315 / (64 pi h^9) * sum_{j : r_ij < h} (h^2 - r_ij^2)^3`,
//! the particle itself included) or the Wendland summation of `wcsph`.

use glam::DVec3;
use rayon::prelude::*;

use crate::kernel::{CourseKernel, WendlandKernel};
use crate::neighbors::{MirrorImages, NeighborLists};
use crate::scene::Plane;

/// Writes the course density (kg/m^3) of every particle into `density`.
pub fn compute(
    neighbors: &NeighborLists,
    positions: &[DVec3],
    mass: f32,
    kernel: &CourseKernel,
    density: &mut [f32],
) {
    let scale = mass * kernel.poly6;
    let h2 = kernel.radius_squared;
    if neighbors.each_pair_once() {
        // Each pair's term once, added to both: the self terms first.
        density.par_iter_mut().for_each(|d| *d = h2 * h2 * h2);
        neighbors.scatter(
            density,
            |i| positions[i],
            |&xi, j| {
                let r2 = (xi - positions[j]).as_vec3().length_squared();
                let z = (h2 - r2).max(0.0);
                let w = z * z * z;
                (z > 0.0).then_some((w, w))
            },
        );
        density.par_iter_mut().for_each(|d| *d *= scale);
        return;
    }
    neighbors.gather(density, |i, list| {
        let xi = positions[i];
        // The self term, r = 0.
        let mut sum = h2 * h2 * h2;
        for j in list {
            let r2 = (xi - positions[j as usize]).as_vec3().length_squared();
            // Lists kept with a skin hold pairs beyond `h`: they add +0.
            let z = (h2 - r2).max(0.0);
            sum += z * z * z;
        }
        scale * sum
    });
}

/// Writes the `wcsph` density (kg/m^3) of every particle into `density`:
/// the summation `rho_i = m sum_j W_ij` over the neighbours, the particle
/// itself, and their mirror images across the reflecting walls near it
/// ([`MirrorImages`]), so a particle at a wall is not under-dense; at the
/// free surface the deficit stays and the pressure clamp handles it.
pub fn summation(
    neighbors: &NeighborLists,
    positions: &[DVec3],
    mass: f32,
    kernel: &WendlandKernel,
    walls: &[Plane],
    density: &mut [f32],
) {
    let support = kernel.support_radius;
    let self_term = kernel.value(0.0);
    neighbors.gather(density, |i, list| {
        let xi = positions[i];
        let mut sum = self_term;
        for j in list {
            let r2 = (xi - positions[j as usize]).as_vec3().length_squared();
            if r2 < kernel.radius_squared {
                sum += kernel.value(r2.sqrt());
            }
        }
        for mirror in MirrorImages::near(xi, walls, support as f64).iter() {
            for j in list.into_iter().map(|j| j as usize).chain([i]) {
                let r = (xi - mirror.position(positions[j])).as_vec3().length();
                if r < support {
                    sum += kernel.value(r);
                }
            }
        }
        mass * sum
    });
}
