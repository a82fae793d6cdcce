//! Consumes a support radius and produces the smoothing kernels: the course
//! model's poly6 and pair-force constants (`docs/course-model.md`,
//! after Müller et al. 2003, "Particle-based fluid simulation for
//! interactive applications"), and the Wendland C2 kernel of the `wcsph`
//! model.

use std::f32::consts::PI;

/// Kernel constants for support radius `h`, in `f32` like the course code.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CourseKernel {
    /// Support radius `h` (m).
    pub support_radius: f32,
    /// `h^2` (m^2), the bound of the distance test `r^2 < h^2`.
    pub radius_squared: f32,
    /// Poly6 normalisation `315 / (64 pi h^9)` (m^-9): `W(r) = poly6 (h^2 - r^2)^3`.
    pub poly6: f32,
    /// Pair-force prefactor `45 / (pi h^5)` (m^-5), before the mass.
    pub pair: f32,
}

impl CourseKernel {
    /// The constants for support radius `h` (m).
    pub fn new(h: f32) -> Self {
        let h2 = h * h;
        CourseKernel {
            support_radius: h,
            radius_squared: h2,
            poly6: 315.0 / (64.0 * PI * h2 * h2 * h2 * h2 * h),
            pair: 45.0 / (PI * h2 * h2 * h),
        }
    }

    /// The poly6 kernel `W(r)` at squared distance `r2 < h^2` (m^-3).
    #[inline]
    pub fn poly6(&self, r2: f32) -> f32 {
        let z = self.radius_squared - r2;
        self.poly6 * z * z * z
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Integrates `W` over the ball of radius `h` on a fine radial grid.
    fn integral(k: &CourseKernel) -> f64 {
        let h = k.support_radius as f64;
        let n = 100_000;
        (0..n)
            .map(|i| {
                let r = (i as f64 + 0.5) / n as f64 * h;
                4.0 * std::f64::consts::PI * r * r * k.poly6((r * r) as f32) as f64 * h / n as f64
            })
            .sum()
    }

    #[test]
    fn poly6_integrates_to_one() {
        for h in [0.01, 0.05, 1.0] {
            let total = integral(&CourseKernel::new(h));
            assert!((total - 1.0).abs() < 1e-4, "h = {h}: integral {total}");
        }
    }

    #[test]
    fn wendland_integrates_to_one() {
        let k = WendlandKernel::new(0.02);
        let h = 0.02f64;
        let n = 100_000;
        let total: f64 = (0..n)
            .map(|i| {
                let r = (i as f64 + 0.5) / n as f64 * h;
                4.0 * std::f64::consts::PI * r * r * k.value(r as f32) as f64 * h / n as f64
            })
            .sum();
        assert!((total - 1.0).abs() < 1e-4, "{total}");
    }

    #[test]
    fn wendland_gradient_matches_a_finite_difference() {
        let k = WendlandKernel::new(1.0);
        for r in [0.1f32, 0.4, 0.7, 0.95] {
            let e = 1e-3;
            let dw = (k.value(r + e) - k.value(r - e)) / (2.0 * e);
            // grad W = g(r) x, so dW/dr = g(r) r.
            let analytic = k.gradient_factor(r) * r;
            assert!(
                (dw - analytic).abs() < 1e-3 * analytic.abs().max(1.0),
                "r = {r}: {dw} vs {analytic}"
            );
        }
    }

    #[test]
    fn wendland_lattice_sum_is_near_one_over_the_cell_volume() {
        let s = 0.01;
        let k = WendlandKernel::new(2.0 * s as f32);
        let sum = k.lattice_sum(s) * s * s * s;
        assert!((sum - 1.0).abs() < 0.05, "{sum}");
    }

    #[test]
    fn wendland_lattice_gradient_is_five_percent_short_at_two_spacings() {
        let k = WendlandKernel::new(0.02);
        let lambda = k.lattice_gradient(0.01);
        assert!((lambda - 0.950).abs() < 1e-3, "{lambda}");
        // Finer lattices converge towards the exact gradient.
        assert!(k.lattice_gradient(0.005) > lambda);
    }

    #[test]
    fn poly6_vanishes_at_the_support_radius() {
        let k = CourseKernel::new(0.05);
        assert_eq!(k.poly6(k.radius_squared), 0.0);
        assert!(k.poly6(0.0) > 0.0);
    }
}

/// The Wendland C2 kernel in 3-D (Wendland 1995; Dehnen & Aly 2012,
/// table 1) with support radius `H`: `W(q) = 21 / (2 pi H^3) (1 - q)^4
/// (1 + 4 q)` for `q = r / H < 1`, the kernel of the `wcsph` model. Its
/// gradient is `grad_i W_ij = -210 / (pi H^5) (1 - q)^3 (x_i - x_j)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WendlandKernel {
    /// Support radius `H` (m).
    pub support_radius: f32,
    /// `H^2` (m^2).
    pub radius_squared: f32,
    /// `21 / (2 pi H^3)` (m^-3).
    pub sigma: f32,
    /// `210 / (pi H^5)` (m^-5).
    pub gradient: f32,
}

impl WendlandKernel {
    /// The constants for support radius `support` (m).
    pub fn new(support: f32) -> Self {
        let h3 = support * support * support;
        WendlandKernel {
            support_radius: support,
            radius_squared: support * support,
            sigma: 21.0 / (2.0 * PI * h3),
            gradient: 210.0 / (PI * h3 * support * support),
        }
    }

    /// `W` at distance `r < H` (m^-3).
    #[inline]
    pub fn value(&self, r: f32) -> f32 {
        let q = r / self.support_radius;
        let t = 1.0 - q;
        self.sigma * t * t * t * t * (1.0 + 4.0 * q)
    }

    /// `g(r)` such that `grad_i W_ij = g(r) (x_i - x_j)` (m^-5), for
    /// `r < H`.
    #[inline]
    pub fn gradient_factor(&self, r: f32) -> f32 {
        let t = 1.0 - r / self.support_radius;
        -self.gradient * t * t * t
    }

    /// The discrete gradient's normalisation on a simple cubic lattice of
    /// `spacing` (1 for an exact gradient): `lambda = V sum_j (x_j - x_i)_x
    /// (grad_i W_ij)_x` over the lattice around a particle, with `V = 1 /
    /// sum_j W_ij` the volume the mass normalisation gives each particle.
    /// The SPH gradient of a linear field is `lambda` times the true one
    /// (0.950 at `H = 2` spacings), so a fluid at rest under gravity needs a
    /// pressure gradient `1 / lambda` times `rho0 g` (5 % steep) unless the
    /// pressure term is scaled by `1 / lambda`.
    pub fn lattice_gradient(&self, spacing: f64) -> f64 {
        let reach = (self.support_radius as f64 / spacing).ceil() as i64;
        let mut sum = 0.0;
        for i in -reach..=reach {
            for j in -reach..=reach {
                for k in -reach..=reach {
                    let r = spacing * ((i * i + j * j + k * k) as f64).sqrt();
                    if r > 0.0 && r < self.support_radius as f64 {
                        // (x_j - x_i)_x = i s and (x_i - x_j)_x = -i s.
                        let x = i as f64 * spacing;
                        sum += x * self.gradient_factor(r as f32) as f64 * -x;
                    }
                }
            }
        }
        sum / self.lattice_sum(spacing)
    }

    /// `sum_j W(|x_j|)` over a simple cubic lattice of `spacing` around a
    /// particle of it, the particle included (m^-3): the kernel sum a fully
    /// surrounded particle of the initial fill sees.
    pub fn lattice_sum(&self, spacing: f64) -> f64 {
        let reach = (self.support_radius as f64 / spacing).ceil() as i64;
        let mut sum = 0.0;
        for i in -reach..=reach {
            for j in -reach..=reach {
                for k in -reach..=reach {
                    let r = spacing * ((i * i + j * j + k * k) as f64).sqrt();
                    if r < self.support_radius as f64 {
                        sum += self.value(r as f32) as f64;
                    }
                }
            }
        }
        sum
    }
}
