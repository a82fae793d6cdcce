//! Consumes the particles near each gauge's line and produces the height of
//! the free surface there, as a wave probe reads it: the top of the highest
//! particle of the fluid's body (at least 3 others within 2 spacings, so
//! spray does not count) within one spacing of the line, measured from the
//! gauge's foot along `-gravity`; 0 where there is none. The top of a
//! particle is its centre plus half a spacing, where its lattice cube ends,
//! so a column of `n` layers standing on the foot reads `n` spacings.
//!
//! The body test of a particle within one spacing of the line needs its
//! neighbours within two spacings, so every particle within three spacings
//! of the line is gathered (each rank its own), ordered by id and tested.

use glam::DVec3;
use rayon::prelude::*;

use super::Gauge;
use crate::io::wire::Wire;
use crate::peers::Peers;
use crate::sim::Simulation;

/// Neighbours a particle needs within [`BODY_RADIUS`] spacings to count as
/// the fluid's body rather than spray.
pub const BODY_NEIGHBORS: usize = 3;

/// The radius of the body test, in spacings.
pub const BODY_RADIUS: f64 = 2.0;

/// A particle near a gauge's line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Point {
    /// The gauge's index in the scene's list.
    pub gauge: u32,
    /// The particle's id.
    pub id: u32,
    /// Its position (m).
    pub position: DVec3,
}

impl Wire for Point {
    const BYTES: usize = 32;
    fn put(self, out: &mut Vec<u8>) {
        self.gauge.put(out);
        self.id.put(out);
        self.position.put(out);
    }
    fn get(b: &[u8]) -> Self {
        Point {
            gauge: u32::get(b),
            id: u32::get(&b[4..]),
            position: DVec3::get(&b[8..]),
        }
    }
}

/// The distance (m) of `x` from the line through `foot` along the unit
/// vector `up`.
fn from_line(x: DVec3, foot: DVec3, up: DVec3) -> f64 {
    let r = x - foot;
    (r - r.dot(up) * up).length()
}

/// The particles of `sim` this process owns within three spacings of each
/// gauge's line (along `up`, a unit vector), in no particular order.
pub fn column_points(
    sim: &Simulation,
    gauges: &[Gauge],
    up: DVec3,
    spacing: f64,
    peers: &impl Peers,
) -> Vec<Point> {
    if gauges.is_empty() {
        return Vec::new();
    }
    let p = sim.particles();
    let reach = (BODY_RADIUS + 1.0) * spacing;
    p.position
        .par_iter()
        .zip(&p.id)
        .flat_map_iter(|(&x, &id)| {
            gauges.iter().enumerate().filter_map(move |(k, g)| {
                (from_line(x, g.position, up) < reach).then_some(Point {
                    gauge: k as u32,
                    id,
                    position: x,
                })
            })
        })
        .collect::<Vec<Point>>()
        .into_iter()
        .filter(|point| !peers.is_copy(point.id))
        .collect()
}

/// Each gauge's height (m) from every process's `points` (sorted here by
/// gauge and id).
pub fn heights(points: &mut [Point], gauges: &[Gauge], up: DVec3, spacing: f64) -> Vec<f64> {
    points.sort_unstable_by_key(|p| (p.gauge, p.id));
    gauges
        .iter()
        .enumerate()
        .map(|(k, g)| {
            let start = points.partition_point(|p| (p.gauge as usize) < k);
            let end = points.partition_point(|p| (p.gauge as usize) <= k);
            let around: Vec<DVec3> = points[start..end].iter().map(|p| p.position).collect();
            height(&around, g.position, up, spacing)
        })
        .collect()
}

/// The height of the free surface above `foot` along `up` (a unit vector)
/// among `around` (every particle within three spacings of the line, in a
/// fixed order): see the module.
pub fn height(around: &[DVec3], foot: DVec3, up: DVec3, spacing: f64) -> f64 {
    let body = in_body(around, BODY_RADIUS * spacing, BODY_NEIGHBORS);
    around
        .iter()
        .zip(&body)
        .filter(|(x, b)| **b && from_line(**x, foot, up) < spacing)
        .map(|(x, _)| (*x - foot).dot(up) + 0.5 * spacing)
        .fold(0.0, f64::max)
}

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

#[cfg(test)]
mod tests {
    use super::*;

    /// A column of `layers` lattice layers on the plane `z = 0`, 5 x 5
    /// particles a layer, centred on the z axis.
    fn column(layers: usize, s: f64) -> Vec<DVec3> {
        let mut v = Vec::new();
        for i in -2..=2 {
            for j in -2..=2 {
                for k in 0..layers {
                    v.push(DVec3::new(i as f64 * s, j as f64 * s, (k as f64 + 0.5) * s));
                }
            }
        }
        v
    }

    #[test]
    fn a_gauge_reads_the_columns_height_and_not_a_drop_above_it() {
        let s = 0.01;
        let mut x = column(12, s);
        x.push(DVec3::new(0.0, 0.0, 0.5));
        let h = height(&x, DVec3::ZERO, DVec3::Z, s);
        assert!((h - 0.12).abs() < 1e-12, "{h}");
        let beside = height(&x, DVec3::new(0.1, 0.0, 0.0), DVec3::Z, s);
        assert_eq!(beside, 0.0);
    }

    #[test]
    fn a_gauge_measures_along_minus_gravity_from_its_foot() {
        let s = 0.01;
        let x: Vec<DVec3> = column(10, s)
            .iter()
            .map(|p| DVec3::new(-p.z, p.y, p.x))
            .collect();
        let h = height(&x, DVec3::ZERO, -DVec3::X, s);
        assert!((h - 0.10).abs() < 1e-12, "{h}");
    }
}
