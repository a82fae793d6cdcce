//! Consumes particle positions and produces the aggregate figures that
//! experiments measure: the surge front on the floor and the residual
//! column height at a wall, ignoring isolated particles (spray).

use glam::DVec3;

/// True for the particles that have at least `min_neighbors` others within
/// `radius`: the body of the fluid, as opposed to isolated spray.
/// O(N log N) through a sort on x; meant for analysis, not the step.
pub fn in_body(positions: &[DVec3], radius: f64, min_neighbors: usize) -> Vec<bool> {
    let mut order: Vec<usize> = (0..positions.len()).collect();
    order.sort_by(|&a, &b| positions[a].x.total_cmp(&positions[b].x));
    let r2 = radius * radius;
    let mut keep = vec![false; positions.len()];
    for (k, &i) in order.iter().enumerate() {
        let xi = positions[i];
        let mut count = 0;
        for &j in order[k + 1..].iter() {
            if positions[j].x - xi.x >= radius {
                break;
            }
            count += usize::from(positions[j].distance_squared(xi) < r2);
        }
        for &j in order[..k].iter().rev() {
            if xi.x - positions[j].x >= radius {
                break;
            }
            count += usize::from(positions[j].distance_squared(xi) < r2);
        }
        keep[i] = count >= min_neighbors;
    }
    keep
}

/// The leading edge of the fluid on the floor, as Martin & Moyce measured
/// it: the largest `axis`-coordinate (m) among body particles (at least 3
/// neighbours within 2 `spacing`s) less than `floor_layer` above the floor
/// `floor_y`. `None` when no particle qualifies.
pub fn surge_front(
    positions: &[DVec3],
    spacing: f64,
    floor_y: f64,
    floor_layer: f64,
    axis: usize,
) -> Option<f64> {
    let body = in_body(positions, 2.0 * spacing, 3);
    positions
        .iter()
        .zip(&body)
        .filter(|(p, b)| **b && p.y - floor_y < floor_layer)
        .map(|(p, _)| p[axis])
        .max_by(f64::total_cmp)
}

/// The height of the fluid at a wall (m above `floor_y`): the highest body
/// particle within `band` of the wall plane `axis = wall`.
pub fn height_at_wall(
    positions: &[DVec3],
    spacing: f64,
    floor_y: f64,
    wall: f64,
    band: f64,
    axis: usize,
) -> Option<f64> {
    let body = in_body(positions, 2.0 * spacing, 3);
    positions
        .iter()
        .zip(&body)
        .filter(|(p, b)| **b && (p[axis] - wall).abs() < band)
        .map(|(p, _)| p.y - floor_y)
        .max_by(f64::total_cmp)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn slab(nx: usize, ny: usize, s: f64) -> Vec<DVec3> {
        let mut v = Vec::new();
        for i in 0..nx {
            for j in 0..ny {
                v.push(DVec3::new(i as f64 * s, j as f64 * s, 0.0));
            }
        }
        v
    }

    #[test]
    fn front_ignores_an_isolated_particle_ahead_of_the_body() {
        let s = 0.01;
        let mut p = slab(10, 4, s);
        p.push(DVec3::new(0.5, 0.0, 0.0));
        let front = surge_front(&p, s, 0.0, 2.0 * s, 0).unwrap();
        assert!((front - 9.0 * s).abs() < 1e-12, "{front}");
    }

    #[test]
    fn height_at_the_wall_is_the_top_of_the_column() {
        let s = 0.01;
        let p = slab(3, 20, s);
        let h = height_at_wall(&p, s, 0.0, 0.0, 1.5 * s, 0).unwrap();
        assert!((h - 19.0 * s).abs() < 1e-12, "{h}");
    }
}
