//! Consumes the neighbour lists and the particles' state and produces
//! their densities and accelerations, by one model per file behind the one
//! [`Physics`] trait: the equation of state, the density and force stages,
//! the time-step bound, the particle mass and the boundaries each model
//! runs with. The step calls the trait and never asks which model it runs.
//!
//! - [`course`]: the course model (poly6 density, the course pair force);
//! - [`wcsph`]: weakly compressible SPH over any [`crate::kernel::Kernel`].
//!
//! Adding a model: a file here with a type implementing [`Physics`] (and
//! [`crate::boundary::BoundaryTerms`] for its pair against a boundary
//! sample), a variant of [`crate::scene::Model`] with its parameters, and
//! its arm in [`build`].

pub mod course;
pub mod wcsph;

use glam::{DVec3, Vec3};

use crate::boundary::{Boundaries, Samples};
use crate::kernel::{Kernel, KernelVisitor};
use crate::neighbors::NeighborLists;
use crate::peers::Peers;
use crate::scene::{Model, Scene, WcsphParams};
use crate::tension::SurfaceTension;
pub use course::Course;
pub use wcsph::Wcsph;

/// The state the force stage reads, all in cell order.
#[derive(Clone, Copy, Debug)]
pub struct ForceInput<'a> {
    /// Positions (m).
    pub position: &'a [DVec3],
    /// Velocities (m/s).
    pub velocity: &'a [Vec3],
    /// Densities (kg/m^3).
    pub density: &'a [f32],
}

/// How a model sets the particle mass of a scene that gives none.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MassRule {
    /// As the course code does: `m = 1`, densities, then `m = rho0
    /// sum(rho) / sum(rho^2)`, summed in `f32` in creation order over the
    /// fluid alone (`rho0 spacing^3` with no particle to sum over).
    Normalised,
    /// This mass (kg).
    Fixed(f32),
}

/// The stages of a step that differ between models. Every method is
/// called by `Simulation` in the order of its step; a model holds its own
/// parameters and scratch, so the step never matches on the model.
pub trait Physics: Send + Sync + std::fmt::Debug {
    /// The model's name in a scene file's `model`.
    fn name(&self) -> &'static str;

    /// The boundaries the model runs `scene` with: the domain's walls and
    /// the solids' samples as its kernel weighs them.
    fn boundaries(&self, scene: &Scene) -> Boundaries;

    /// Particle mass (kg).
    fn mass(&self) -> f32;

    /// Sets the particle mass (kg) and what follows from it.
    fn set_mass(&mut self, mass: f32);

    /// How the mass of a scene that gives none is set.
    fn mass_rule(&self) -> MassRule;

    /// Reference density `rho0` (kg/m^3).
    fn rest_density(&self) -> f32;

    /// The speed of sound `c0` (m/s).
    fn sound_speed(&self) -> f64;

    /// The length the Courant and force conditions of `dt = "auto"` use (m).
    fn smoothing_length(&self) -> f64;

    /// A bound on the step beyond those conditions (s): surface tension's.
    fn time_step_bound(&self) -> f64 {
        f64::INFINITY
    }

    /// The largest density (kg/m^3) the model describes, if it has one
    /// (`Simulation::check_physical`).
    fn max_density(&self) -> Option<f32> {
        None
    }

    /// True when the model's sums take lists that hold each pair once.
    fn each_pair_once(&self) -> bool;

    /// The pressure (Pa) of the equation of state at `density` (kg/m^3).
    fn pressure(&self, density: f32) -> f32;

    /// Stage 4: every particle's density (kg/m^3) into `out`, the
    /// boundaries' share included.
    fn density(
        &self,
        neighbors: &NeighborLists,
        positions: &[DVec3],
        boundaries: &Boundaries,
        out: &mut [f32],
    );

    /// Stage 5: every particle's acceleration (m/s^2) into `acceleration`,
    /// under `gravity` (m/s^2), the boundaries' share included; `peers`
    /// hold the other parts of a distributed simulation, with which a model
    /// trades what it computes between its passes.
    fn forces(
        &mut self,
        neighbors: &NeighborLists,
        input: &ForceInput<'_>,
        boundaries: (&Boundaries, Vec3),
        peers: &mut dyn Peers,
        acceleration: &mut [Vec3],
    );

    /// Stage 6, for a model that integrates its densities: advances every
    /// particle's `density` (kg/m^3) over the step `dt` (s) at the rate its
    /// last stage 5 found. Nothing for a model that sums them.
    fn advance_density(&self, _density: &mut [f32], _dt: f64) {}

    /// The force (N) the fluid exerts on each of the `samples` at the
    /// state `input` (the reaction to their share of stage 5).
    fn sample_forces(&self, samples: &Samples, input: &ForceInput<'_>) -> Vec<DVec3>;

    /// The surface tension, when the model has one.
    fn tension(&self) -> Option<&SurfaceTension> {
        None
    }

    /// Bytes held by the model's scratch.
    fn allocated_bytes(&self) -> usize {
        0
    }

    /// A boxed copy.
    fn clone_box(&self) -> Box<dyn Physics>;
}

impl Clone for Box<dyn Physics> {
    fn clone(&self) -> Self {
        self.clone_box()
    }
}

/// The model `scene` runs, with unit mass.
pub fn build(scene: &Scene) -> Box<dyn Physics> {
    match &scene.model {
        Model::Course(params) => Box::new(Course::new(scene, params)),
        Model::Wcsph(params) => {
            let support = scene.support_radius as f32;
            params.kernel.visit(support, WcsphOf { scene, params })
        }
    }
}

/// [`build`]'s visit of the kernel a `wcsph` scene chose.
struct WcsphOf<'a> {
    scene: &'a Scene,
    params: &'a WcsphParams,
}

impl KernelVisitor for WcsphOf<'_> {
    type Output = Box<dyn Physics>;

    fn visit<K: Kernel>(self, kernel: K) -> Box<dyn Physics> {
        Box::new(Wcsph::new(self.scene, self.params, kernel))
    }
}
