//! Consumes the support radius and produces the constants of the course
//! model's kernels: poly6 for density, and the pair-force prefactor.
//!
//! Both follow `../shared/reference/course-model.md` (after Müller et al.
//! 2003, "Particle-based fluid simulation for interactive applications").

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
    fn poly6_vanishes_at_the_support_radius() {
        let k = CourseKernel::new(0.05);
        assert_eq!(k.poly6(k.radius_squared), 0.0);
        assert!(k.poly6(0.0) > 0.0);
    }
}
