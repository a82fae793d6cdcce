//! Consumes accelerations and produces the next positions and velocities by
//! the course's leapfrog, then applies the domain's walls: damped reflection
//! (restitution 0.75 by default) or open sides that let particles leave.

use glam::{DVec3, Vec3};
use rayon::prelude::*;

use crate::particles::Particles;
use crate::scene::{Domain, Wall};

/// Particles per parallel task of the integrator.
const CHUNK: usize = 4096;

/// What the walls need: the domain and the restitution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Walls {
    /// The domain and the rule of each side.
    pub domain: Domain,
    /// Fraction of the speed kept at a reflecting wall.
    pub restitution: f64,
    /// Free slip (`wcsph`): a reflection scales only the wall-normal
    /// velocity, instead of the course's rewind and damping of all three.
    pub free_slip: bool,
}

impl Walls {
    /// The walls of `domain`.
    pub fn new(domain: Domain, restitution: f64, free_slip: bool) -> Self {
        Walls {
            domain,
            restitution,
            free_slip,
        }
    }
}

/// The first leapfrog step, when no half-step velocity exists yet:
/// `vh = v + a dt/2; v = v + a dt; x = x + vh dt`; then the walls, as
/// [`apply_walls`] (in the same pass over the particles). Returns how many
/// particles crossed an open side.
pub fn leapfrog_start(p: &mut Particles, dt: f64, walls: &Walls, escaped: &mut Vec<bool>) -> usize {
    let dtf = dt as f32;
    advance(p, walls, escaped, |x, v, vh, a| {
        *vh = *v + a * (0.5 * dtf);
        *v += a * dtf;
        *x += vh.as_dvec3() * dt;
    })
}

/// Every later step: `vh = vh + a dt; v = vh + a dt/2; x = x + vh dt`; then
/// the walls, as [`leapfrog_start`].
///
/// With a step `dt` that differs from the previous one `dt_prev` (`dt =
/// "auto"`), the kick that moves `vh` from the middle of the last step to the
/// middle of this one spans `(dt_prev + dt) / 2`; for equal steps that is
/// exactly `dt`, the course's formula, bit for bit.
pub fn leapfrog_step(
    p: &mut Particles,
    dt_prev: f64,
    dt: f64,
    walls: &Walls,
    escaped: &mut Vec<bool>,
) -> usize {
    let dtf = dt as f32;
    let kick = (0.5 * (dt_prev + dt)) as f32;
    advance(p, walls, escaped, |x, v, vh, a| {
        *vh += a * kick;
        *v = *vh + a * (0.5 * dtf);
        *x += vh.as_dvec3() * dt;
    })
}

/// One parallel pass: `update` then the walls on every particle; writes
/// into `escaped[i]` whether particle `i` crossed an open side and returns
/// how many did.
fn advance(
    p: &mut Particles,
    walls: &Walls,
    escaped: &mut Vec<bool>,
    update: impl Fn(&mut DVec3, &mut Vec3, &mut Vec3, Vec3) + Sync,
) -> usize {
    escaped.resize(p.len(), false);
    p.position
        .par_iter_mut()
        .zip(p.velocity.par_iter_mut())
        .zip(p.half_velocity.par_iter_mut())
        .zip(p.acceleration.par_iter())
        .zip(escaped.par_iter_mut())
        .with_min_len(CHUNK)
        .for_each(|((((x, v), vh), &a), out)| {
            update(x, v, vh, a);
            *out = wall(walls, x, v, vh);
        });
    escaped.iter().filter(|&&e| e).count()
}

/// The course's damped reflection at the wall `barrier` on `axis`
/// (`docs/course-model.md`, "Damped reflecting walls"): the
/// particle is moved back along `v` by the fraction `1 - restitution` of the
/// time since it crossed, mirrored, and both velocities are scaled.
#[inline]
fn damp_reflect(
    axis: usize,
    barrier: f64,
    restitution: f64,
    x: &mut DVec3,
    v: &mut Vec3,
    vh: &mut Vec3,
) {
    if v[axis] == 0.0 {
        return;
    }
    let t_bounce = (x[axis] - barrier) / v[axis] as f64;
    *x -= v.as_dvec3() * ((1.0 - restitution) * t_bounce);
    x[axis] = 2.0 * barrier - x[axis];
    v[axis] = -v[axis];
    vh[axis] = -vh[axis];
    let e = restitution as f32;
    *v *= e;
    *vh *= e;
}

/// A free-slip reflection at the wall `barrier` on `axis`: the position is
/// mirrored and the wall-normal velocity reversed and scaled by
/// `restitution`; the tangential velocity is kept.
#[inline]
fn free_slip_reflect(
    axis: usize,
    barrier: f64,
    restitution: f64,
    x: &mut DVec3,
    v: &mut Vec3,
    vh: &mut Vec3,
) {
    x[axis] = 2.0 * barrier - x[axis];
    let e = restitution as f32;
    v[axis] *= -e;
    vh[axis] *= -e;
}

/// Applies the walls to every particle, in the course's order x_min, x_max,
/// y_min, y_max, z_min, z_max. Writes into `escaped[i]` whether particle `i`
/// crossed an open side (it is to be removed) and returns how many did.
///
/// Departure from the course code, which this issue requires: after the six
/// reflections a particle can still lie outside, because the rewind along
/// `v` on a later axis moves it on the axes already handled (or because
/// `v = 0` on the axis it crossed). Each coordinate is then clamped onto the
/// reflecting wall it lies beyond, so every particle is inside the closed box
/// after every step; the velocity is left as the reflections set it.
pub fn apply_walls(p: &mut Particles, walls: &Walls, escaped: &mut Vec<bool>) -> usize {
    escaped.resize(p.len(), false);
    p.position
        .par_iter_mut()
        .zip(p.velocity.par_iter_mut())
        .zip(p.half_velocity.par_iter_mut())
        .zip(escaped.par_iter_mut())
        .with_min_len(CHUNK)
        .for_each(|(((x, v), vh), out)| *out = wall(walls, x, v, vh));
    escaped.iter().filter(|&&e| e).count()
}

/// The walls of [`apply_walls`] on one particle; true when it crossed an
/// open side.
#[inline]
fn wall(walls: &Walls, x: &mut DVec3, v: &mut Vec3, vh: &mut Vec3) -> bool {
    let domain = &walls.domain;
    let restitution = walls.restitution;
    let mut open = false;
    let mut reflected = false;
    for axis in 0..3 {
        for (side, barrier) in [(0, domain.min[axis]), (1, domain.max[axis])] {
            let beyond = if side == 0 {
                x[axis] < barrier
            } else {
                x[axis] > barrier
            };
            if !beyond {
                continue;
            }
            match domain.walls[2 * axis + side] {
                Wall::Reflect if walls.free_slip => {
                    free_slip_reflect(axis, barrier, restitution, x, v, vh);
                    reflected = true;
                }
                Wall::Reflect => {
                    damp_reflect(axis, barrier, restitution, x, v, vh);
                    reflected = true;
                }
                Wall::Open => open = true,
            }
        }
    }
    if !reflected {
        return open;
    }
    for axis in 0..3 {
        if x[axis] < domain.min[axis] && domain.walls[2 * axis] == Wall::Reflect {
            x[axis] = domain.min[axis];
        }
        if x[axis] > domain.max[axis] && domain.walls[2 * axis + 1] == Wall::Reflect {
            x[axis] = domain.max[axis];
        }
    }
    open || (0..3).any(|a| x[a] < domain.min[a] || x[a] > domain.max[a])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Slip;

    fn unit_box(walls: [Wall; 6]) -> Walls {
        let domain = Domain {
            min: DVec3::ZERO,
            max: DVec3::ONE,
            walls,
            slip: [Slip::Free; 6],
        };
        Walls::new(domain, 0.75, false)
    }

    fn one(x: DVec3, v: Vec3) -> Particles {
        Particles::with_velocities(vec![v], vec![x])
    }

    #[test]
    fn reflection_mirrors_and_damps_like_the_course() {
        let mut p = one(DVec3::new(0.5, -0.01, 0.5), Vec3::new(0.0, -1.0, 0.0));
        let mut escaped = Vec::new();
        apply_walls(&mut p, &unit_box([Wall::Reflect; 6]), &mut escaped);
        // tbounce = 0.01; rewind by 0.25 * 0.01 along v: y = -0.0075; mirror: 0.0075.
        assert!((p.position[0].y - 0.0075).abs() < 1e-12);
        assert_eq!(p.velocity[0], Vec3::new(0.0, 0.75, 0.0));
        assert_eq!(p.half_velocity[0], Vec3::new(0.0, 0.75, 0.0));
        assert!(!escaped[0]);
    }

    #[test]
    fn particle_crossing_two_walls_ends_inside() {
        // Past x_min and y_min at once, moving fast along x: the y rewind
        // moves x back outside, which the course code leaves there.
        let mut p = one(DVec3::new(-0.001, -0.3, 0.5), Vec3::new(-1.0, -0.1, 0.0));
        let mut escaped = Vec::new();
        apply_walls(&mut p, &unit_box([Wall::Reflect; 6]), &mut escaped);
        let x = p.position[0];
        assert!(
            x.cmpge(DVec3::ZERO).all() && x.cmple(DVec3::ONE).all(),
            "{x}"
        );
    }

    #[test]
    fn open_side_marks_the_particle_as_escaped() {
        let mut walls = [Wall::Reflect; 6];
        walls[3] = Wall::Open;
        let mut p = one(DVec3::new(0.5, 1.2, 0.5), Vec3::new(0.0, 1.0, 0.0));
        let mut escaped = Vec::new();
        assert_eq!(apply_walls(&mut p, &unit_box(walls), &mut escaped), 1);
        assert!(escaped[0]);
    }

    #[test]
    fn leapfrog_start_then_step_follows_constant_acceleration() {
        let mut p = one(DVec3::ZERO, Vec3::ZERO);
        p.acceleration[0] = Vec3::new(0.0, -10.0, 0.0);
        let dt = 1e-3;
        // Walls far away: the fall never reaches them.
        let mut walls = unit_box([Wall::Reflect; 6]);
        walls.domain.min = DVec3::splat(-10.0);
        let mut escaped = Vec::new();
        assert_eq!(leapfrog_start(&mut p, dt, &walls, &mut escaped), 0);
        for _ in 0..99 {
            leapfrog_step(&mut p, dt, dt, &walls, &mut escaped);
        }
        // Leapfrog with vh from the start step: x_n = -a dt^2 n^2 / 2 exactly.
        let t = 100.0 * dt;
        assert!(
            (p.position[0].y + 5.0 * t * t).abs() < 1e-6,
            "{}",
            p.position[0].y
        );
        assert!((p.velocity[0].y + 10.0 * t as f32).abs() < 1e-4);
    }
}
