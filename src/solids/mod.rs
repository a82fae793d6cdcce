//! Consumes the validated `[[solid]]` entries of a scene and produces their
//! geometry: signed distances for the fill (no fluid starts inside or on a
//! solid), surface samples for the boundary ([`boundary`]), and triangles
//! for the output.

pub mod boundary;
pub mod mesh;

use glam::{DQuat, DVec3};
use rayon::prelude::*;

use mesh::TriMesh;

/// The shape of a static obstacle, in scene coordinates.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum SolidShape {
    /// A box of half-sides `half` around `center`, turned by `rotation`.
    Box {
        /// Centre (m).
        center: DVec3,
        /// Half the side along each of the box's own axes (m).
        half: DVec3,
        /// Turns the box's own axes into the scene's.
        rotation: DQuat,
    },
    /// A ball.
    Sphere {
        /// Centre (m).
        center: DVec3,
        /// Radius (m).
        radius: f64,
    },
    /// A closed cylinder along the unit vector `axis` through `center`.
    Cylinder {
        /// Centre (m).
        center: DVec3,
        /// Unit direction of the axis.
        axis: DVec3,
        /// Radius (m).
        radius: f64,
        /// Total length along the axis (m).
        length: f64,
    },
    /// A closed triangle mesh read from a file, already transformed.
    Mesh(TriMesh),
}

/// A static obstacle of a scene.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Solid {
    /// Its name in messages and output (`solid 0` unless given).
    pub name: String,
    /// Where it is.
    pub shape: SolidShape,
    /// `wcsph`: true when the fluid sticks to it (the viscous term acts on
    /// the boundary samples), false for free slip.
    pub no_slip: bool,
    /// How it moves (prescribed; the fluid does not push it).
    #[serde(default)]
    pub motion: Motion,
    /// `wcsph` with surface tension: the strength of its pull on the fluid
    /// over the fluid's own cohesion ([`crate::tension`]); 0 for none.
    #[serde(default)]
    pub adhesion: f64,
}

/// A prescribed rigid motion of a solid: where the material point that
/// starts at `x0` is at time `t`, and how fast it moves there.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Motion {
    /// At rest.
    #[default]
    Static,
    /// `x(t) = x0 + v t`.
    Velocity {
        /// Velocity (m/s).
        velocity: DVec3,
    },
    /// Rotation about the line through `center` along `omega`, at
    /// `|omega|` rad/s (right-handed).
    Rotation {
        /// A point of the axis (m).
        center: DVec3,
        /// Angular velocity (rad/s).
        omega: DVec3,
    },
    /// `x(t) = x0 + amplitude sin(2 pi t / period)`: a wave paddle.
    Oscillation {
        /// Amplitude (m), along the direction of the motion.
        amplitude: DVec3,
        /// Period (s).
        period: f64,
    },
}

impl Motion {
    /// True for [`Motion::Static`].
    pub fn is_static(&self) -> bool {
        matches!(self, Motion::Static)
    }

    /// Where the point that starts at `x0` is at time `t` (s).
    pub fn position(&self, x0: DVec3, t: f64) -> DVec3 {
        match *self {
            Motion::Static => x0,
            Motion::Velocity { velocity } => x0 + velocity * t,
            Motion::Rotation { center, omega } => {
                let turn = DQuat::from_scaled_axis(omega * t);
                center + turn * (x0 - center)
            }
            Motion::Oscillation { amplitude, period } => {
                x0 + amplitude * (std::f64::consts::TAU * t / period).sin()
            }
        }
    }

    /// The velocity (m/s) of the point that starts at `x0`, at time `t`.
    pub fn velocity(&self, x0: DVec3, t: f64) -> DVec3 {
        match *self {
            Motion::Static => DVec3::ZERO,
            Motion::Velocity { velocity } => velocity,
            Motion::Rotation { center, omega } => omega.cross(self.position(x0, t) - center),
            Motion::Oscillation { amplitude, period } => {
                let w = std::f64::consts::TAU / period;
                amplitude * w * (w * t).cos()
            }
        }
    }

    /// The rigid transform of the motion at time `t`, applied to `mesh`
    /// (for the output of moving solids).
    pub fn moved(&self, mesh: &TriMesh, t: f64) -> TriMesh {
        TriMesh {
            vertices: mesh.vertices.iter().map(|&x| self.position(x, t)).collect(),
            triangles: mesh.triangles.clone(),
        }
    }
}

/// Signed distance of `q` from a box of half-sides `half` centred at the
/// origin: negative inside.
fn box_distance(q: DVec3, half: DVec3) -> f64 {
    let d = q.abs() - half;
    d.max(DVec3::ZERO).length() + d.max_element().min(0.0)
}

/// Two unit vectors that make a right-handed frame with the unit `axis`.
pub fn frame_of(axis: DVec3) -> (DVec3, DVec3) {
    axis.any_orthonormal_pair()
}

impl SolidShape {
    /// Signed distance of `p` from the surface (m): negative inside. Exact
    /// for the primitives; for meshes the distance to the nearest triangle,
    /// negative where the winding number says inside.
    pub fn signed_distance(&self, p: DVec3) -> f64 {
        match self {
            SolidShape::Box {
                center,
                half,
                rotation,
            } => box_distance(rotation.inverse() * (p - *center), *half),
            SolidShape::Sphere { center, radius } => (p - *center).length() - radius,
            SolidShape::Cylinder {
                center,
                axis,
                radius,
                length,
            } => {
                let d = p - *center;
                let along = d.dot(*axis);
                let across = (d - along * *axis).length();
                let q = glam::DVec2::new(across - radius, along.abs() - 0.5 * length);
                q.max(glam::DVec2::ZERO).length() + q.max_element().min(0.0)
            }
            SolidShape::Mesh(m) => {
                let d = m.distance(p);
                if m.contains(p) { -d } else { d }
            }
        }
    }

    /// The smallest axis-aligned box holding the shape.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        match self {
            SolidShape::Box {
                center,
                half,
                rotation,
            } => {
                let extent = (0..3)
                    .map(|a| {
                        let mut axis = DVec3::ZERO;
                        axis[a] = half[a];
                        (*rotation * axis).abs()
                    })
                    .sum::<DVec3>();
                (*center - extent, *center + extent)
            }
            SolidShape::Sphere { center, radius } => (*center - *radius, *center + *radius),
            SolidShape::Cylinder {
                center,
                axis,
                radius,
                length,
            } => {
                let across = (DVec3::ONE - *axis * *axis).max(DVec3::ZERO);
                let extent = axis.abs() * (0.5 * length) + across.map(f64::sqrt) * *radius;
                (*center - extent, *center + extent)
            }
            SolidShape::Mesh(m) => m.bounds(),
        }
    }

    /// Area of the surface (m^2).
    pub fn area(&self) -> f64 {
        use std::f64::consts::PI;
        match self {
            SolidShape::Box { half, .. } => {
                8.0 * (half.x * half.y + half.y * half.z + half.z * half.x)
            }
            SolidShape::Sphere { radius, .. } => 4.0 * PI * radius * radius,
            SolidShape::Cylinder { radius, length, .. } => 2.0 * PI * radius * (radius + length),
            SolidShape::Mesh(m) => m.area(),
        }
    }

    /// Points on the surface about `spacing` apart, in a fixed order: the
    /// boundary samples.
    pub fn sample_surface(&self, spacing: f64) -> Vec<DVec3> {
        match self {
            SolidShape::Box {
                center,
                half,
                rotation,
            } => box_surface(*half, spacing)
                .into_iter()
                .map(|q| *center + *rotation * q)
                .collect(),
            SolidShape::Sphere { center, radius } => sphere_surface(*radius, spacing)
                .into_iter()
                .map(|q| *center + q)
                .collect(),
            SolidShape::Cylinder {
                center,
                axis,
                radius,
                length,
            } => {
                let (u, v) = frame_of(*axis);
                cylinder_surface(*radius, *length, spacing)
                    .into_iter()
                    .map(|q| *center + q.x * u + q.y * v + q.z * *axis)
                    .collect()
            }
            SolidShape::Mesh(m) => m.sample_surface(spacing),
        }
    }

    /// The boundary samples of the shape for a fluid of lattice `spacing`:
    /// points about `apart` from each other on the surface moved half a
    /// spacing into the solid. The fill keeps fluid half a spacing outside the
    /// surface, so the first fluid layer lies one spacing from the samples,
    /// as it lies one spacing from its neighbours inside the fluid, and the
    /// surface itself is where the fluid's lattice cubes end.
    pub fn boundary_samples(&self, spacing: f64, apart: f64) -> Vec<DVec3> {
        let inset = 0.5 * spacing;
        match self {
            SolidShape::Box {
                center,
                half,
                rotation,
            } => SolidShape::Box {
                center: *center,
                half: (*half - inset).max(DVec3::ZERO),
                rotation: *rotation,
            }
            .sample_surface(apart),
            SolidShape::Sphere { center, radius } => SolidShape::Sphere {
                center: *center,
                radius: (radius - inset).max(0.0),
            }
            .sample_surface(apart),
            SolidShape::Cylinder {
                center,
                axis,
                radius,
                length,
            } => SolidShape::Cylinder {
                center: *center,
                axis: *axis,
                radius: (radius - inset).max(0.0),
                length: (length - spacing).max(0.0),
            }
            .sample_surface(apart),
            SolidShape::Mesh(m) => {
                let flip = if m.signed_volume() < 0.0 { -1.0 } else { 1.0 };
                m.sample_surface(apart)
                    .into_par_iter()
                    .map(|p| p - inset * flip * m.normal_near(p))
                    .collect()
            }
        }
    }

    /// A triangulation of the surface, for the output: exact for boxes and
    /// meshes, 1280 triangles for a sphere, 64 segments for a cylinder.
    pub fn triangles(&self) -> TriMesh {
        match self {
            SolidShape::Box {
                center,
                half,
                rotation,
            } => box_mesh(*half).transformed(DVec3::ONE, *rotation, *center),
            SolidShape::Sphere { center, radius } => TriMesh::icosphere(*center, *radius, 3),
            SolidShape::Cylinder {
                center,
                axis,
                radius,
                length,
            } => {
                let (u, v) = frame_of(*axis);
                let local = cylinder_mesh(*radius, *length, 64);
                TriMesh {
                    vertices: local
                        .vertices
                        .iter()
                        .map(|q| *center + q.x * u + q.y * v + q.z * *axis)
                        .collect(),
                    triangles: local.triangles,
                }
            }
            SolidShape::Mesh(m) => m.clone(),
        }
    }
}

/// The points of a grid of about `spacing` that lie on the surface of the
/// box of half-sides `half` around the origin: each face's grid, edges and
/// corners once.
fn box_surface(half: DVec3, spacing: f64) -> Vec<DVec3> {
    let n = (2.0 * half / spacing).ceil().max(DVec3::ONE).as_uvec3();
    let step = 2.0 * half / n.as_dvec3();
    let mut out = Vec::new();
    for i in 0..=n.x {
        for j in 0..=n.y {
            for k in 0..=n.z {
                let on_face = i == 0 || i == n.x || j == 0 || j == n.y || k == 0 || k == n.z;
                if on_face {
                    let q = DVec3::new(i as f64, j as f64, k as f64) * step - half;
                    out.push(q);
                }
            }
        }
    }
    out
}

/// About `area / spacing^2` points spread evenly over the sphere of
/// `radius` around the origin: the Fibonacci lattice (González 2010,
/// Math. Geosci. 42:49).
fn sphere_surface(radius: f64, spacing: f64) -> Vec<DVec3> {
    let n = (4.0 * std::f64::consts::PI * radius * radius / (spacing * spacing))
        .round()
        .max(4.0) as usize;
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - (2.0 * i as f64 + 1.0) / n as f64;
            let r = (1.0 - z * z).sqrt();
            let phi = golden * i as f64;
            radius * DVec3::new(r * phi.cos(), r * phi.sin(), z)
        })
        .collect()
}

/// Points about `spacing` apart on a closed cylinder of `radius` and
/// `length` along z around the origin: rings along the side, concentric
/// rings on the two caps.
fn cylinder_surface(radius: f64, length: f64, spacing: f64) -> Vec<DVec3> {
    use std::f64::consts::TAU;
    let ring = |r: f64, z: f64, out: &mut Vec<DVec3>| {
        let n = (TAU * r / spacing).round().max(1.0) as usize;
        for k in 0..n {
            let phi = TAU * k as f64 / n as f64;
            out.push(DVec3::new(r * phi.cos(), r * phi.sin(), z));
        }
    };
    let mut out = Vec::new();
    let rows = (length / spacing).ceil().max(1.0) as usize;
    for k in 0..=rows {
        ring(
            radius,
            -0.5 * length + length * k as f64 / rows as f64,
            &mut out,
        );
    }
    let rings = (radius / spacing).ceil().max(1.0) as usize;
    for z in [-0.5 * length, 0.5 * length] {
        out.push(DVec3::new(0.0, 0.0, z));
        for k in 1..rings {
            ring(radius * k as f64 / rings as f64, z, &mut out);
        }
    }
    out
}

/// The 12 outward triangles of the box of half-sides `half` around the
/// origin.
fn box_mesh(half: DVec3) -> TriMesh {
    let vertices = (0..8)
        .map(|c| {
            DVec3::new(
                if c & 1 == 0 { -half.x } else { half.x },
                if c & 2 == 0 { -half.y } else { half.y },
                if c & 4 == 0 { -half.z } else { half.z },
            )
        })
        .collect();
    // Two triangles per face, counter-clockwise seen from outside.
    let faces: [[u32; 4]; 6] = [
        [0, 4, 6, 2],
        [1, 3, 7, 5],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 2, 3, 1],
        [4, 5, 7, 6],
    ];
    let triangles = faces
        .iter()
        .flat_map(|&[a, b, c, d]| [[a, b, c], [a, c, d]])
        .collect();
    TriMesh {
        vertices,
        triangles,
    }
}

/// A closed cylinder of `radius` and `length` along z around the origin,
/// `segments` around, outward triangles.
fn cylinder_mesh(radius: f64, length: f64, segments: u32) -> TriMesh {
    use std::f64::consts::TAU;
    let mut vertices = vec![
        DVec3::new(0.0, 0.0, -0.5 * length),
        DVec3::new(0.0, 0.0, 0.5 * length),
    ];
    for k in 0..segments {
        let phi = TAU * k as f64 / segments as f64;
        let (s, c) = phi.sin_cos();
        vertices.push(DVec3::new(radius * c, radius * s, -0.5 * length));
        vertices.push(DVec3::new(radius * c, radius * s, 0.5 * length));
    }
    let mut triangles = Vec::new();
    for k in 0..segments {
        let (b0, t0) = (2 + 2 * k, 3 + 2 * k);
        let (b1, t1) = (2 + 2 * ((k + 1) % segments), 3 + 2 * ((k + 1) % segments));
        triangles.extend([[b0, b1, t1], [b0, t1, t0], [0, b1, b0], [1, t0, t1]]);
    }
    TriMesh {
        vertices,
        triangles,
    }
}

/// A rotation by `degrees` about x, then y, then z (scene key `rotate`).
pub fn rotation_xyz(degrees: DVec3) -> DQuat {
    let r = degrees * (std::f64::consts::PI / 180.0);
    DQuat::from_rotation_z(r.z) * DQuat::from_rotation_y(r.y) * DQuat::from_rotation_x(r.x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shapes() -> Vec<SolidShape> {
        vec![
            SolidShape::Box {
                center: DVec3::new(0.1, 0.2, 0.3),
                half: DVec3::new(0.1, 0.2, 0.05),
                rotation: rotation_xyz(DVec3::new(10.0, 20.0, 30.0)),
            },
            SolidShape::Sphere {
                center: DVec3::new(-0.1, 0.0, 0.2),
                radius: 0.15,
            },
            SolidShape::Cylinder {
                center: DVec3::ZERO,
                axis: DVec3::new(1.0, 1.0, 0.0).normalize(),
                radius: 0.1,
                length: 0.4,
            },
        ]
    }

    #[test]
    fn surface_samples_lie_on_the_surface_and_cover_it() {
        let s = 0.01;
        for shape in shapes() {
            let samples = shape.sample_surface(s);
            for &p in &samples {
                assert!(shape.signed_distance(p).abs() < 1e-9, "{shape:?}: {p}");
            }
            // About one sample per spacing squared of surface.
            let density = samples.len() as f64 * s * s / shape.area();
            assert!((0.7..1.5).contains(&density), "{shape:?}: {density}");
        }
    }

    #[test]
    fn bounds_hold_every_sample_and_are_tight() {
        for shape in shapes() {
            let (lo, hi) = shape.bounds();
            let samples = shape.sample_surface(0.005);
            let (mut a, mut b) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
            for &p in &samples {
                assert!(p.cmpge(lo - 1e-9).all() && p.cmple(hi + 1e-9).all(), "{p}");
                a = a.min(p);
                b = b.max(p);
            }
            assert!((a - lo).abs().max_element() < 0.01, "{shape:?}");
            assert!((b - hi).abs().max_element() < 0.01, "{shape:?}");
        }
    }

    #[test]
    fn triangles_enclose_the_shape_volume() {
        for shape in shapes() {
            let mesh = shape.triangles();
            let exact = match &shape {
                SolidShape::Box { half, .. } => 8.0 * half.element_product(),
                SolidShape::Sphere { radius, .. } => {
                    4.0 / 3.0 * std::f64::consts::PI * radius.powi(3)
                }
                SolidShape::Cylinder { radius, length, .. } => {
                    std::f64::consts::PI * radius * radius * length
                }
                SolidShape::Mesh(m) => m.volume(),
            };
            let v = mesh.volume();
            assert!(
                (v - exact).abs() < 0.01 * exact,
                "{shape:?}: {v} vs {exact}"
            );
        }
    }

    #[test]
    fn motions_move_points_as_their_velocity_says() {
        let x0 = DVec3::new(0.3, -0.2, 0.1);
        let motions = [
            Motion::Velocity {
                velocity: DVec3::new(1.0, 0.0, -0.5),
            },
            Motion::Rotation {
                center: DVec3::new(0.1, 0.0, 0.0),
                omega: DVec3::new(0.0, 0.0, 2.0),
            },
            Motion::Oscillation {
                amplitude: DVec3::new(0.05, 0.0, 0.0),
                period: 0.7,
            },
        ];
        for m in motions {
            for t in [0.0, 0.13, 1.1] {
                let e = 1e-6;
                let numeric = (m.position(x0, t + e) - m.position(x0, t - e)) / (2.0 * e);
                assert!(
                    (numeric - m.velocity(x0, t)).length() < 1e-6,
                    "{m:?} at {t}"
                );
            }
            assert_eq!(m.position(x0, 0.0), x0);
        }
    }

    #[test]
    fn signed_distance_is_negative_inside_and_exact_outside() {
        let b = &shapes()[0];
        let SolidShape::Box {
            center, rotation, ..
        } = b
        else {
            unreachable!()
        };
        assert!((b.signed_distance(*center) + 0.05).abs() < 1e-12);
        let out = *center + *rotation * DVec3::new(0.0, 0.0, 0.15);
        assert!((b.signed_distance(out) - 0.1).abs() < 1e-12);
    }
}
