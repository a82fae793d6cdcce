//! Consumes particle positions and produces the aggregate figures that
//! experiments measure: the surge front on the floor, the residual column
//! height at a wall (ignoring isolated particles, spray) and the pressure
//! at a point; and compares simulated curves with an experiment's tables.

use glam::DVec3;

use crate::kernel::Kernel;
pub use crate::probes::in_body;
use crate::probes::pressure;
use crate::run::advance_to_frame;
use crate::scene::Scene;
use crate::sim::Simulation;

pub mod droplet;
pub mod spheric;

/// The pressure the fluid exerts at `point` (Pa), as a `[[probe]]` there
/// reads it ([`crate::probes::pressure`]): the Shepard mean over the fluid
/// within `kernel`'s support of `p_f + rho_f g . (point - x_f)`, the
/// fluid's pressure carried to the point with its hydrostatic head (Adami,
/// Hu & Adams 2012, eq. 27, as for a wall particle), summed in id order;
/// 0 where the fluid's kernel-weighted volume there is below
/// [`crate::probes::DRY_VOLUME`] (the sensor is dry). `sim`'s particles
/// carry the densities; each particle's pressure comes from the model's
/// equation of state.
pub fn pressure_at<K: Kernel>(sim: &Simulation, kernel: &K, gravity: DVec3, point: DVec3) -> f64 {
    let mut terms = pressure::terms(sim, kernel, gravity, &[point]);
    pressure::reduce(&mut terms, 1)[0]
}

/// The mean pressure (Pa) the fluid exerts on a patch of a solid's face, as
/// a transducer's membrane reads it: the force on the boundary samples
/// (`sim.sample_forces()`) within `radius` of `centre` along the face,
/// pressed against the face's outward `normal`, over the area those
/// samples stand for. Where the patch is dry its samples feel no force and
/// count with zero, unlike [`pressure_at`], which averages only the fluid
/// that is there. Mirror images of samples across a reflecting side of the
/// domain count as the face's continuation behind it (a patch that reaches
/// below the floor reads the floor's mirror image). The samples of a face
/// lie half the fluid's `spacing` inside it; those within a quarter spacing
/// of that plane are the face's. 0 when no sample qualifies.
pub fn face_pressure(
    sim: &Simulation,
    forces: &[DVec3],
    spacing: f64,
    centre: DVec3,
    normal: DVec3,
    radius: f64,
) -> f64 {
    let Some(boundary) = sim.samples() else {
        return 0.0;
    };
    let normal = normal.normalize();
    let (mut push, mut area) = (0.0, 0.0);
    for (b, (&x, f)) in boundary.positions().iter().zip(forces).enumerate() {
        let r = x - centre;
        let across = r.dot(normal);
        let along = r - across * normal;
        if (across + 0.5 * spacing).abs() < 0.25 * spacing && along.length() < radius {
            push -= f.dot(normal);
            area += boundary.sample_area(b);
        }
    }
    if area > 0.0 { push / area } else { 0.0 }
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

/// A measured curve `y(x)`, sorted by `x`: a column of an experiment's
/// table or a simulated series.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Curve {
    /// The points `(x, y)`, in increasing `x`.
    pub points: Vec<(f64, f64)>,
}

impl Curve {
    /// The curve through `points`, sorted by `x`.
    pub fn new(mut points: Vec<(f64, f64)>) -> Self {
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
        Curve { points }
    }

    /// Parses a two-column CSV table: lines starting with `#` are comments,
    /// the first other line is the header, then one `x,y` pair per line.
    pub fn parse_csv(text: &str) -> Result<Self, String> {
        let mut points = Vec::new();
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim_start().starts_with('#') && !l.trim().is_empty());
        lines.next();
        for (number, line) in lines {
            let mut fields = line.split(',').map(|f| f.trim().parse::<f64>());
            match (fields.next(), fields.next()) {
                (Some(Ok(x)), Some(Ok(y))) => points.push((x, y)),
                _ => {
                    return Err(format!(
                        "line {}: expected two numbers, got {line:?}",
                        number + 1
                    ));
                }
            }
        }
        Ok(Curve::new(points))
    }

    /// `y` at `x` by linear interpolation; `None` outside the curve.
    pub fn at(&self, x: f64) -> Option<f64> {
        let k = self.points.partition_point(|p| p.0 < x);
        if k == self.points.len() {
            return None;
        }
        let (x1, y1) = self.points[k];
        if x1 == x {
            return Some(y1);
        }
        let (x0, y0) = *self.points.get(k.checked_sub(1)?)?;
        Some(y0 + (y1 - y0) * (x - x0) / (x1 - x0))
    }
}

/// How far a simulated curve lies from an experiment's points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Deviation {
    /// Experimental points compared.
    pub points: usize,
    /// Mean of `|y_sim - y_exp|` (absolute) or of `|y_sim - y_exp| / |y_exp|`
    /// (relative).
    pub mean: f64,
    /// Largest of the same.
    pub max: f64,
}

/// Compares `simulated` with the experimental points whose `x` lies in
/// `range`, reading the simulation at `x - shift` (a positive shift delays
/// the simulation, as for a gate that took time to lift). Relative errors
/// when `relative`, else absolute. `None` when no point can be compared.
pub fn deviation(
    simulated: &Curve,
    experiment: &Curve,
    range: std::ops::RangeInclusive<f64>,
    shift: f64,
    relative: bool,
) -> Option<Deviation> {
    let errors: Vec<f64> = experiment
        .points
        .iter()
        .filter(|(x, _)| range.contains(x))
        .filter_map(|&(x, y)| {
            let s = simulated.at(x - shift)?;
            Some(if relative {
                (s - y).abs() / y.abs()
            } else {
                (s - y).abs()
            })
        })
        .collect();
    if errors.is_empty() {
        return None;
    }
    Some(Deviation {
        points: errors.len(),
        mean: errors.iter().sum::<f64>() / errors.len() as f64,
        max: errors.iter().copied().fold(0.0, f64::max),
    })
}

/// The surge front and the residual height of a column collapse (Martin &
/// Moyce 1952) in the experiment's dimensionless variables, one point per
/// output frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Collapse {
    /// `Z = z / a` against `T = t sqrt(2 g / a)` (their Table 2, `n^2 = 2`).
    pub front: Curve,
    /// `H = eta / (2 a)` against `tau = t sqrt(g / a)` (their Table 6).
    pub height: Curve,
}

/// Runs `scene` (a column of width `a` against the wall `x = domain.min.x`
/// on the floor `y = domain.min.y`) through its frames and records the
/// collapse as Martin & Moyce measured it: the front is the leading edge of
/// the body on the floor ([`surge_front`] within two spacings of the floor,
/// isolated particles ignored), the height that of the body within two
/// spacings of the back wall ([`height_at_wall`]). A particle stands for a
/// cube of side `spacing`, so the fluid's edge lies half a spacing beyond
/// the outermost particle centre, and both are read there. Stops early when
/// `on_frame` returns false.
pub fn column_collapse(
    scene: &Scene,
    a: f64,
    mut on_frame: impl FnMut(&Simulation) -> bool,
) -> Collapse {
    let mut sim = Simulation::new(scene);
    let g = scene.gravity.length();
    let (floor, wall) = (scene.domain.min.y, scene.domain.min.x);
    let s = scene.spacing;
    let mut collapse = Collapse::default();
    let (mut front, mut height) = (Vec::new(), Vec::new());
    for frame in 0..scene.frames {
        advance_to_frame(&mut sim, scene, frame);
        let t = sim.time();
        let x = &sim.particles().position;
        if let Some(z) = surge_front(x, s, floor, 2.0 * s, 0) {
            front.push((t * (2.0 * g / a).sqrt(), (z + 0.5 * s - wall) / a));
        }
        if let Some(eta) = height_at_wall(x, s, floor, wall, 2.0 * s, 0) {
            height.push((t * (g / a).sqrt(), (eta + 0.5 * s) / (2.0 * a)));
        }
        if !on_frame(&sim) {
            break;
        }
    }
    collapse.front = Curve::new(front);
    collapse.height = Curve::new(height);
    collapse
}

/// One moment of a column settling under gravity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settling {
    /// Simulated time (s).
    pub time: f64,
    /// The fitted `dp / d(depth)` over `rho0 |g|`: 1 in exact hydrostatics.
    pub gradient_ratio: f64,
    /// Kinetic energy over `M |g| H` (total mass, column height).
    pub kinetic_ratio: f64,
}

/// The least-squares slope of pressure against depth (m below `y = 0`,
/// gravity along `-y`) over the particles that `select` keeps (Pa/m);
/// `None` for fewer than two distinct depths.
pub fn pressure_gradient(
    positions: &[DVec3],
    pressures: &[f32],
    select: impl Fn(DVec3) -> bool,
) -> Option<f64> {
    let (mut n, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (x, &p) in positions.iter().zip(pressures) {
        if select(*x) {
            let (depth, p) = (-x.y, p as f64);
            n += 1.0;
            sx += depth;
            sy += p;
            sxx += depth * depth;
            sxy += depth * p;
        }
    }
    let denominator = n * sxx - sx * sx;
    (n >= 2.0 && denominator > 0.0).then(|| (n * sxy - sx * sy) / denominator)
}

/// Runs `scene` (fluid at rest on the floor `y = domain.min.y` of a closed
/// tank, gravity along `-y`) to time `until`, sampling every `every`
/// seconds the hydrostatic pressure gradient and the kinetic energy. The
/// gradient is fitted over the particles more than three spacings from
/// the floor, the side walls `x = const` and the initial free surface,
/// so that neither the walls nor the surface's kernel deficit enter it.
pub fn settling(scene: &Scene, until: f64, every: f64) -> Vec<Settling> {
    let mut sim = Simulation::new(scene);
    let margin = 3.0 * scene.spacing;
    let (lo, hi) = (scene.domain.min, scene.domain.max);
    let top = sim
        .particles()
        .position
        .iter()
        .map(|x| x.y)
        .fold(f64::MIN, f64::max);
    let column = top - lo.y;
    let g = scene.gravity.length();
    let weight = sim.particles().len() as f64 * sim.mass() as f64 * g * column;
    let inside = |x: DVec3| {
        x.y > lo.y + margin && x.y < top - margin && x.x > lo.x + margin && x.x < hi.x - margin
    };
    let mut samples = Vec::new();
    let mut k = 0u32;
    loop {
        let t = k as f64 * every;
        while sim.time() < t {
            sim.step_until(t);
        }
        sim.refresh_density();
        let gradient = pressure_gradient(&sim.particles().position, &sim.pressures(), inside);
        samples.push(Settling {
            time: sim.time(),
            gradient_ratio: gradient.unwrap_or(f64::NAN) / (scene.rest_density * g),
            kinetic_ratio: sim.kinetic_energy() / weight,
        });
        if t >= until {
            return samples;
        }
        k += 1;
    }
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
    fn curve_interpolates_linearly_and_not_outside() {
        let c = Curve::parse_csv("# comment\nx,y\n0,0\n2,4\n").unwrap();
        assert_eq!(c.at(1.0), Some(2.0));
        assert_eq!(c.at(2.0), Some(4.0));
        assert_eq!(c.at(0.0), Some(0.0));
        assert_eq!(c.at(-0.1), None);
        assert_eq!(c.at(2.1), None);
        assert!(
            Curve::parse_csv("x,y\n1,a\n")
                .unwrap_err()
                .contains("line 2")
        );
    }

    #[test]
    fn deviation_reads_the_simulation_at_the_shifted_time() {
        let sim = Curve::new(vec![(0.0, 1.0), (10.0, 11.0)]);
        let exp = Curve::new(vec![(2.0, 2.0), (4.0, 4.0), (20.0, 0.0)]);
        let d = deviation(&sim, &exp, 0.0..=5.0, 0.0, false).unwrap();
        assert_eq!((d.points, d.mean, d.max), (2, 1.0, 1.0));
        let shifted = deviation(&sim, &exp, 0.0..=5.0, 1.0, true).unwrap();
        assert_eq!((shifted.mean, shifted.max), (0.0, 0.0));
    }

    #[test]
    fn height_at_the_wall_is_the_top_of_the_column() {
        let s = 0.01;
        let p = slab(3, 20, s);
        let h = height_at_wall(&p, s, 0.0, 0.0, 1.5 * s, 0).unwrap();
        assert!((h - 19.0 * s).abs() < 1e-12, "{h}");
    }
}
