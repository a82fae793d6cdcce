//! Consumes cell-sorted positions (and for the continuity form velocities
//! and densities), their neighbour lists and the walls' mirror images and
//! produces each particle's `wcsph` density by summation, or its rate of
//! change by the continuity equation with density diffusion.

use glam::{DVec3, Vec3};

use crate::boundary::Boundary;
use crate::kernel::Kernel;
use crate::neighbors::NeighborLists;

/// Writes the `wcsph` density (kg/m^3) of every particle into `density`:
/// the summation `rho_i = m sum_j W_ij` over the neighbours, the particle
/// itself, and their mirror images across the reflecting walls near it
/// (`walls.images`), so a particle at a wall is not under-dense; at the
/// free surface the deficit stays and the pressure clamp handles it.
pub fn summation<K: Kernel>(
    neighbors: &NeighborLists,
    positions: &[DVec3],
    mass: f32,
    kernel: &K,
    walls: &impl Boundary,
    density: &mut [f32],
) {
    let support = kernel.support_radius();
    let radius_squared = kernel.radius_squared();
    let self_term = kernel.value(0.0);
    neighbors.gather(density, |i, list| {
        let xi = positions[i];
        let mut sum = self_term;
        for j in list {
            let r2 = (xi - positions[j as usize]).as_vec3().length_squared();
            if r2 < radius_squared {
                sum += kernel.value(r2.sqrt());
            }
        }
        for mirror in walls.images(xi).iter() {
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

/// What the continuity equation's rate ([`rate`]) needs besides the state.
#[derive(Clone, Copy, Debug)]
pub struct Continuity<'a, K: Kernel> {
    /// Kernel.
    pub kernel: &'a K,
    /// Particle mass (kg).
    pub mass: f32,
    /// `delta h c0` (m^2/s), the diffusion's strength (`h = H / 2`); 0 for
    /// none.
    pub diffusion: f32,
    /// Reference density `rho0` (kg/m^3).
    pub rest_density: f32,
    /// `1 / c0^2` (s^2/m^2).
    pub inverse_c0_squared: f32,
    /// Gravity (m/s^2).
    pub gravity: Vec3,
}

impl<K: Kernel> Continuity<'_, K> {
    /// `rho^H_j - rho^H_i` (kg/m^3) for `d = x_i - x_j`: how much denser the
    /// Tait equation of state makes a fluid at rest under gravity at `x_j`
    /// than at `x_i` (Fourtakas et al. 2019),
    /// `rho0 ((1 + 7 y)^(1/7) - 1)` with `y = g . (x_j - x_i) / c0^2`, here
    /// `rho0 (y - 3 y^2)`, its expansion to second order: `y` is below 10^-3
    /// on every shipped scene, so the third order's `13 y^3` is below 10^-8.
    #[inline(always)]
    fn hydrostatic_difference(&self, d: Vec3) -> f32 {
        let y = -self.gravity.dot(d) * self.inverse_c0_squared;
        self.rest_density * y * (1.0 - 3.0 * y)
    }
}

/// Writes `d rho_i / dt` (kg/m^3/s) of every particle into `out`, the
/// continuity equation with the diffusive term of Fourtakas et al. (2019,
/// Comput. Fluids 190:346), as DualSPHysics ships it:
///
/// `d rho_i/dt = sum_j m (v_i - v_j) . grad_i W_ij
///             + 2 delta h c0 sum_j (rho_j - rho_i - rho^H_ji) (x_j - x_i) . grad_i W_ij / r_ij^2 m / rho_j`
///
/// The first sum runs over the neighbours and their mirror images across
/// the walls near the particle (and the particle's own), with the images'
/// mirrored velocities, so the walls compress the fluid that moves into
/// them. The diffusion (Molteni & Colagrossi 2009's term with the dynamic
/// density `rho_j - rho_i` less its hydrostatic part `rho^H_ji`, so that a
/// fluid at rest under gravity keeps its density gradient) runs over the
/// fluid alone: images and boundary samples carry no density of their own
/// to diffuse, as DualSPHysics applies the term. `(x_j - x_i) . grad_i W_ij
/// / r^2 = -g(r)` for `grad_i W_ij = g(r) (x_i - x_j)`.
pub fn rate<K: Kernel>(
    neighbors: &NeighborLists,
    (positions, velocities, density): (&[DVec3], &[Vec3], &[f32]),
    c: &Continuity<'_, K>,
    walls: &impl Boundary,
    out: &mut [f32],
) {
    let kernel = c.kernel;
    let radius_squared = kernel.radius_squared();
    neighbors.gather(out, |i, list| {
        let (xi, vi, rho_i) = (positions[i], velocities[i], density[i]);
        let (mut divergence, mut diffusion) = (0.0f32, 0.0f32);
        for j in list {
            let j = j as usize;
            let d = (xi - positions[j]).as_vec3();
            let r2 = d.length_squared();
            if r2 == 0.0 || r2 >= radius_squared {
                continue;
            }
            let g = kernel.gradient_factor(r2.sqrt());
            divergence += g * (vi - velocities[j]).dot(d);
            let rho_j = density[j];
            diffusion += g * (rho_j - rho_i - c.hydrostatic_difference(d)) / rho_j;
        }
        for mirror in walls.images(xi).iter() {
            for j in list.into_iter().map(|j| j as usize).chain([i]) {
                let d = (xi - mirror.position(positions[j])).as_vec3();
                let r2 = d.length_squared();
                if r2 == 0.0 || r2 >= radius_squared {
                    continue;
                }
                let g = kernel.gradient_factor(r2.sqrt());
                divergence += g * (vi - mirror.velocity(velocities[j])).dot(d);
            }
        }
        c.mass * (divergence - 2.0 * c.diffusion * diffusion)
    });
}
