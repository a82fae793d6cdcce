//! Consumes the scene's domain and solids and the fluid's state and
//! produces what stands where the fluid ends: the domain's sides at
//! integration ([`walls`]: reflection or an open side), the mirror images
//! of the fluid across `wcsph`'s free-slip sides ([`mirror`]) and the
//! solids' boundary samples ([`samples`]), all behind the one [`Boundary`]
//! interface that the model's density and force stages call.
//!
//! A boundary model gives the fluid's sums two kinds of partner: images of
//! fluid particles, which the model's pair loop meets inside its own sums
//! (they carry the fluid's mass, density and pressure), and boundary
//! points with lists of their own, whose terms are added after the fluid's
//! with the model's [`BoundaryTerms`]. Adding a boundary model: a type
//! here implementing [`Boundary`], a field of [`Boundaries`] built from the
//! scene, and its share of each method of `Boundaries`.

pub mod mirror;
pub mod samples;
pub mod walls;

use glam::{DVec3, Vec3};

use crate::geometry::MirrorImages;
use crate::kernel::Kernel;
use crate::tension::SurfaceTension;
pub use mirror::MirrorWalls;
pub use samples::Samples;
pub use walls::Walls;

/// A fluid particle as a boundary term sees it.
#[derive(Clone, Copy, Debug)]
pub struct FluidPoint {
    /// Position (m).
    pub position: DVec3,
    /// Velocity (m/s).
    pub velocity: Vec3,
    /// Density (kg/m^3).
    pub density: f32,
    /// Pressure of the model's equation of state (Pa).
    pub pressure: f32,
}

/// A boundary sample as a fluid particle near it sees it.
#[derive(Clone, Copy, Debug)]
pub struct SamplePoint {
    /// `x_i - x_b` (m).
    pub offset: Vec3,
    /// The fluid mass the sample stands for, `Psi_b = rho0 V_b` (kg).
    pub mass: f32,
    /// The fluid particle's velocity relative to the solid's surface there
    /// (m/s).
    pub relative_velocity: Vec3,
    /// True when the fluid sticks to the solid.
    pub no_slip: bool,
}

/// What a model tells its boundaries: its kernel, its equation of state
/// and its pair term against a boundary sample.
pub trait BoundaryTerms: Sync {
    /// The model's kernel.
    type Kernel: Kernel;

    /// The kernel boundary points are weighed with.
    fn kernel(&self) -> &Self::Kernel;

    /// Particle mass (kg).
    fn mass(&self) -> f32;

    /// The pressure (Pa) of the model's equation of state at `density`.
    fn pressure(&self, density: f32) -> f32;

    /// The acceleration (m/s^2) of the fluid particle `fluid` from `sample`.
    fn sample_pair(&self, fluid: &FluidPoint, sample: &SamplePoint) -> Vec3;
}

/// One boundary model: what it adds to the fluid's sums at each stage. A
/// model without a share of some stage keeps the default, which adds
/// nothing.
pub trait Boundary: Sync {
    /// The mirror images of the fluid near a particle at `x`, which the
    /// model's pair loops count as partners of the fluid's own mass.
    #[inline]
    fn images(&self, _x: DVec3) -> MirrorImages {
        MirrorImages::default()
    }

    /// Stage 3: lays the boundary out at time `t` (s) and finds the
    /// boundary points near each of the cell-sorted `fluid` positions.
    fn search(&mut self, _fluid: &[DVec3], _t: f64) {}

    /// True when the boundary moves, so that [`Boundary::search`] must run
    /// every step even while the fluid's lists are kept.
    fn moves(&self) -> bool {
        false
    }

    /// Stage 4: adds the boundary points' share to every fluid density
    /// (kg/m^3), weighed with `kernel`.
    fn add_density(&self, _kernel: &impl Kernel, _fluid: &[DVec3], _density: &mut [f32]) {}

    /// Stage 5: adds the boundary points' acceleration of every fluid
    /// particle, with the `model`'s terms.
    fn add_forces(
        &self,
        _model: &impl BoundaryTerms,
        _fluid: (&[DVec3], &[Vec3], &[f32]),
        _acceleration: &mut [Vec3],
    ) {
    }

    /// Stage 5, with the continuity density: adds the boundary points'
    /// share of every fluid particle's `d rho / dt` (kg/m^3/s) from the
    /// fluid's `(positions, velocities)`, weighed with `kernel`.
    fn add_density_rate(
        &self,
        _kernel: &impl Kernel,
        _fluid: (&[DVec3], &[Vec3]),
        _rate: &mut [f32],
    ) {
    }

    /// Stage 5, with surface tension: adds the boundary's adhesion.
    fn add_adhesion(
        &self,
        _tension: &SurfaceTension,
        _fluid: &[DVec3],
        _acceleration: &mut [Vec3],
    ) {
    }

    /// Bytes held.
    fn allocated_bytes(&self) -> usize {
        0
    }
}

/// The boundaries of one simulation, as its scene chose them: the step
/// calls these, and they call each model they hold.
#[derive(Clone, Debug)]
pub struct Boundaries {
    /// The domain's sides at integration.
    pub walls: Walls,
    /// The reflecting sides' mirror images of the fluid (`wcsph`).
    pub mirror: Option<MirrorWalls>,
    /// The solids' boundary samples, when the scene has solids.
    pub samples: Option<Samples>,
}

impl Boundary for Boundaries {
    #[inline]
    fn images(&self, x: DVec3) -> MirrorImages {
        self.mirror
            .as_ref()
            .map_or_else(MirrorImages::default, |m| m.images(x))
    }

    fn search(&mut self, fluid: &[DVec3], t: f64) {
        if let Some(s) = &mut self.samples {
            s.search(fluid, t);
        }
    }

    fn moves(&self) -> bool {
        self.samples.as_ref().is_some_and(Boundary::moves)
    }

    fn add_density(&self, kernel: &impl Kernel, fluid: &[DVec3], density: &mut [f32]) {
        if let Some(s) = &self.samples {
            s.add_density(kernel, fluid, density);
        }
    }

    fn add_forces(
        &self,
        model: &impl BoundaryTerms,
        fluid: (&[DVec3], &[Vec3], &[f32]),
        acceleration: &mut [Vec3],
    ) {
        if let Some(s) = &self.samples {
            s.add_forces(model, fluid, acceleration);
        }
    }

    fn add_density_rate(&self, kernel: &impl Kernel, fluid: (&[DVec3], &[Vec3]), rate: &mut [f32]) {
        if let Some(s) = &self.samples {
            s.add_density_rate(kernel, fluid, rate);
        }
    }

    fn add_adhesion(&self, tension: &SurfaceTension, fluid: &[DVec3], acceleration: &mut [Vec3]) {
        if let Some(s) = &self.samples {
            s.add_adhesion(tension, fluid, acceleration);
        }
    }

    fn allocated_bytes(&self) -> usize {
        self.mirror.as_ref().map_or(0, Boundary::allocated_bytes)
            + self.samples.as_ref().map_or(0, Boundary::allocated_bytes)
    }
}
