//! Consumes a drop's particle positions and pressures and produces the
//! figures the surface tension validation compares with analytic results:
//! the drop's equivalent radius, the pressure at its core, its principal
//! radii and sphericity, and the contact angle of a drop resting on a wall.

use glam::{DMat3, DVec3};

/// The radius of the sphere of the drop's volume: `count` particles of
/// `volume` each (m^3).
pub fn equivalent_radius(count: usize, volume: f64) -> f64 {
    (3.0 * count as f64 * volume / (4.0 * std::f64::consts::PI)).cbrt()
}

/// The mean centre of `positions`.
pub fn centre(positions: &[DVec3]) -> DVec3 {
    positions.iter().copied().sum::<DVec3>() / positions.len().max(1) as f64
}

/// The mean of `pressures` over the particles within `radius` of the
/// drop's centre (Pa): the pressure inside the drop, away from the
/// surface layer whose kernel sums are truncated.
pub fn core_pressure(positions: &[DVec3], pressures: &[f32], radius: f64) -> f64 {
    let c = centre(positions);
    let (sum, n) = positions
        .iter()
        .zip(pressures)
        .filter(|(x, _)| x.distance(c) < radius)
        .fold((0.0, 0usize), |(s, n), (_, &p)| (s + p as f64, n + 1));
    sum / n.max(1) as f64
}

/// The drop's principal radii, smallest first (m): the semi-axes of the
/// uniform ellipsoid with the same second moments (`<x'^2> = a^2 / 5`
/// along each principal axis), and those axes (columns of the matrix).
pub fn principal_radii(positions: &[DVec3]) -> ([f64; 3], DMat3) {
    let c = centre(positions);
    let mut m = DMat3::ZERO;
    for x in positions {
        let d = *x - c;
        m += DMat3::from_cols(d * d.x, d * d.y, d * d.z);
    }
    let m = m * (1.0 / positions.len().max(1) as f64);
    let (values, axes) = symmetric_eigen(m);
    (values.map(|l| (5.0 * l.max(0.0)).sqrt()), axes)
}

/// Smallest over largest principal radius: 1 for a sphere.
pub fn sphericity(positions: &[DVec3]) -> f64 {
    let (r, _) = principal_radii(positions);
    r[0] / r[2]
}

/// Eigenvalues (ascending) and eigenvectors (columns) of the symmetric
/// matrix `m`, by cyclic Jacobi rotations.
fn symmetric_eigen(m: DMat3) -> ([f64; 3], DMat3) {
    let mut a = m.to_cols_array_2d();
    let mut v = DMat3::IDENTITY.to_cols_array_2d();
    for _ in 0..50 {
        let off = a[0][1].powi(2) + a[0][2].powi(2) + a[1][2].powi(2);
        if off < 1e-30 * (a[0][0].powi(2) + a[1][1].powi(2) + a[2][2].powi(2)) {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q] == 0.0 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = if theta == 0.0 {
                1.0
            } else {
                theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt())
            };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for k in 0..3 {
                let (akp, akq) = (a[k][p], a[k][q]);
                a[k][p] = c * akp - s * akq;
                a[k][q] = s * akp + c * akq;
            }
            for k in 0..3 {
                let (apk, aqk) = (a[p][k], a[q][k]);
                a[p][k] = c * apk - s * aqk;
                a[q][k] = s * apk + c * aqk;
            }
            for row in v.iter_mut() {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let mut order = [0, 1, 2];
    order.sort_by(|&i, &j| a[i][i].total_cmp(&a[j][j]));
    let vecs = DMat3::from_cols_array_2d(&v).transpose();
    let cols = order.map(|i| vecs.col(i));
    (order.map(|i| a[i][i]), DMat3::from_cols(cols[0], cols[1], cols[2]))
}

/// The contact angle (degrees) of a drop of volume `volume` (m^3) resting
/// on the plane `axis = offset`, whose top reaches `height` above it (m):
/// the spherical cap of that height and volume, `V = pi b^2 (3 R - b) / 3`,
/// meets the plane at `cos(theta) = 1 - b / R`.
pub fn cap_contact_angle(volume: f64, height: f64) -> f64 {
    let b = height;
    let r = (3.0 * volume / (std::f64::consts::PI * b * b) + b) / 3.0;
    (1.0 - b / r).clamp(-1.0, 1.0).acos().to_degrees()
}

/// The height of a drop above the plane `axis = offset` (m): its highest
/// particle plus half a `spacing` (a particle stands for the cube around it).
pub fn height_above(positions: &[DVec3], axis: usize, offset: f64, spacing: f64) -> f64 {
    positions
        .iter()
        .map(|x| x[axis] - offset)
        .fold(f64::NEG_INFINITY, f64::max)
        + 0.5 * spacing
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::random::SplitMix64;

    fn ellipsoid(a: DVec3, n: usize) -> Vec<DVec3> {
        let mut rng = SplitMix64::new(7);
        let mut points = Vec::with_capacity(n);
        while points.len() < n {
            let p = DVec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) * 2.0 - 1.0;
            if p.length_squared() < 1.0 {
                points.push(p * a);
            }
        }
        points
    }

    #[test]
    fn principal_radii_of_a_uniform_ellipsoid_are_its_semi_axes() {
        let points = ellipsoid(DVec3::new(3.0, 1.0, 2.0), 200_000);
        let (r, _) = principal_radii(&points);
        for (got, want) in r.iter().zip([1.0, 2.0, 3.0]) {
            assert!((got - want).abs() < 0.01 * want, "{r:?}");
        }
    }

    #[test]
    fn principal_axes_follow_a_rotated_ellipsoid() {
        let rot = glam::DQuat::from_rotation_z(0.5);
        let points: Vec<DVec3> = ellipsoid(DVec3::new(3.0, 1.0, 1.5), 100_000)
            .into_iter()
            .map(|p| rot * p)
            .collect();
        let (_, axes) = principal_radii(&points);
        let longest = axes.col(2);
        assert!(longest.dot(rot * DVec3::X).abs() > 0.999, "{longest}");
    }

    #[test]
    fn a_hemisphere_meets_its_plane_at_ninety_degrees() {
        let r: f64 = 2.0;
        let volume = 2.0 / 3.0 * std::f64::consts::PI * r.powi(3);
        assert!((cap_contact_angle(volume, r) - 90.0).abs() < 1e-9);
        // A cap of a quarter of the radius: cos theta = 3/4.
        let b = 0.5;
        let v = std::f64::consts::PI * b * b * (3.0 * r - b) / 3.0;
        assert!((cap_contact_angle(v, b) - 0.75f64.acos().to_degrees()).abs() < 1e-9);
    }
}
