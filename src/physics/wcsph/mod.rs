//! Consumes a `wcsph` scene and produces its model: weakly compressible SPH
//! (Monaghan 1994, 2005; Becker & Teschner 2007) over any [`Kernel`]: the
//! density by summation or by the continuity equation with density
//! diffusion ([`density`]), the Tait equation of state, the
//! momentum equation with artificial viscosity and surface tension
//! ([`forces`]), free-slip walls of mirror images, and the solids'
//! boundary samples with the pair term of [`Wcsph::sample_pair`].

pub mod density;
pub mod forces;

use glam::{DVec3, Mat3, Vec3};
use rayon::prelude::*;

use super::{ForceInput, MassRule, Physics};
use crate::boundary::{
    Boundaries, Boundary, BoundaryTerms, FluidPoint, MirrorWalls, SamplePoint, Samples, Walls,
};
use crate::geometry::Plane;
use crate::kernel::Kernel;
use crate::neighbors::NeighborLists;
use crate::peers::Peers;
use crate::scene::{DensityForm, Scene, Tension, WcsphParams};
use crate::tension::{SurfaceTension, stress};
pub use forces::WcsphForce;

/// The largest `wcsph` density, over `rho0`, that the model describes
/// (`Simulation::check_physical`): with `c0` ten times the fastest flow,
/// densities stay within about 1 % of `rho0`; 1.3 `rho0` means a Tait
/// pressure of 5.3 times `rho0 c0^2 / 7`, a state no flow of the model
/// reaches.
pub const MAX_DENSITY_RATIO: f32 = 1.3;

/// The `wcsph` model over kernel `K`, with its scratch.
#[derive(Clone, Debug)]
pub struct Wcsph<K: Kernel> {
    force: WcsphForce<K>,
    /// `H / 2` (m), the length of its Courant condition.
    smoothing_length: f64,
    /// `c0` (m/s).
    sound_speed: f64,
    /// `rho0 / sum_j W_ij` over the fill's lattice (kg): the mass that
    /// starts the fluid at rest density.
    lattice_mass: f32,
    /// The fill's lattice spacing (m).
    spacing: f64,
    /// The reflecting sides, for their adhesion.
    planes: Vec<Plane>,
    /// The scene's surface tension and adhesion, and the forces they give
    /// at the current mass.
    settings: Tension,
    tension: Option<SurfaceTension>,
    /// Scratch: every particle's `s p / rho^2`.
    pressure_terms: Vec<f32>,
    /// Scratch: every particle's surface stress term `Pi / rho^2`.
    stress_terms: Vec<Mat3>,
    /// `delta h c0` (m^2/s) of the continuity density; `None` for the
    /// summation.
    continuity: Option<f32>,
    /// Scratch of the continuity density: every particle's `d rho / dt`
    /// at the last stage 5 (kg/m^3/s).
    density_rate: Vec<f32>,
}

impl<K: Kernel> Wcsph<K> {
    /// The model of `scene` with `params` and `kernel`, with unit mass.
    pub fn new(scene: &Scene, params: &WcsphParams, kernel: K) -> Self {
        Wcsph {
            force: WcsphForce {
                pressure_scale: (1.0 / kernel.lattice_gradient(scene.spacing)) as f32,
                kernel,
                mass: 1.0,
                rest_density: scene.rest_density as f32,
                sound_speed: params.sound_speed as f32,
                alpha: params.alpha as f32,
                gravity: scene.gravity.as_vec3(),
            },
            smoothing_length: 0.5 * scene.support_radius,
            sound_speed: params.sound_speed,
            lattice_mass: (scene.rest_density / kernel.lattice_sum(scene.spacing)) as f32,
            spacing: scene.spacing,
            planes: scene.domain.reflecting_planes(),
            settings: params.tension.clone(),
            tension: None,
            pressure_terms: Vec::new(),
            stress_terms: Vec::new(),
            continuity: match params.density {
                DensityForm::Summation => None,
                DensityForm::Continuity { delta } => {
                    Some((delta * 0.5 * scene.support_radius * params.sound_speed) as f32)
                }
            },
            density_rate: Vec::new(),
        }
    }

    /// Stage 4 of the continuity density: the particles that have none yet
    /// (a fill or an emitter's layer, density 0) get the summation's, but
    /// at least `rho0` (at a free surface the summation misses the mass
    /// beyond it, which the continuity equation would keep as a lasting
    /// deficit); the others keep the density they carry.
    fn weigh_new(
        &self,
        neighbors: &NeighborLists,
        positions: &[DVec3],
        boundaries: &Boundaries,
        out: &mut [f32],
    ) {
        if !out.contains(&0.0) {
            return;
        }
        let f = &self.force;
        let mut summed = vec![0.0; out.len()];
        density::summation(
            neighbors,
            positions,
            f.mass,
            &f.kernel,
            boundaries,
            &mut summed,
        );
        boundaries.add_density(&f.kernel, positions, &mut summed);
        for (rho, new) in out.iter_mut().zip(summed) {
            if *rho == 0.0 {
                *rho = new.max(f.rest_density);
            }
        }
    }

    /// Stage 5 of the continuity density: every particle's `d rho / dt`,
    /// the copies' from their owners.
    fn density_rate(
        &mut self,
        neighbors: &NeighborLists,
        input: &ForceInput<'_>,
        boundaries: &Boundaries,
        peers: &mut dyn Peers,
    ) {
        let Some(diffusion) = self.continuity else {
            return;
        };
        let f = &self.force;
        let c0 = f.sound_speed;
        let continuity = density::Continuity {
            kernel: &f.kernel,
            mass: f.mass,
            diffusion,
            rest_density: f.rest_density,
            inverse_c0_squared: 1.0 / (c0 * c0),
            gravity: f.gravity,
        };
        let state = (input.position, input.velocity, input.density);
        self.density_rate.resize(input.density.len(), 0.0);
        density::rate(
            neighbors,
            state,
            &continuity,
            boundaries,
            &mut self.density_rate,
        );
        let fluid = (input.position, input.velocity);
        boundaries.add_density_rate(&f.kernel, fluid, &mut self.density_rate);
        peers.share_density(&mut self.density_rate);
    }

    /// With surface tension: every particle's surface stress term, the
    /// copies' from their owners.
    fn stress(&mut self, neighbors: &NeighborLists, input: &ForceInput<'_>, peers: &mut dyn Peers) {
        let Some(sigma) = self
            .tension
            .as_ref()
            .and_then(SurfaceTension::stress_coefficient)
        else {
            return;
        };
        let f = &self.force;
        stress::terms(
            neighbors,
            input.position,
            input.density,
            f.mass,
            &f.kernel,
            sigma,
            &mut self.stress_terms,
        );
        peers.share_stress(&mut self.stress_terms);
    }
}

impl<K: Kernel> BoundaryTerms for Wcsph<K> {
    type Kernel = K;

    fn kernel(&self) -> &K {
        &self.force.kernel
    }

    fn mass(&self) -> f32 {
        self.force.mass
    }

    fn pressure(&self, density: f32) -> f32 {
        self.force.pressure(density)
    }

    /// The pair term of Akinci et al. (2012, eqs. 10-11) against a sample
    /// standing for fluid mass `Psi_b`, with the particle's own density
    /// (`rho_b = rho_i`) and its pressure carried to the sample with the
    /// hydrostatic head (`p_b = p_i + rho_i g . (x_b - x_i)`,
    /// [`WcsphForce::extrapolated_term`]), and the viscosity against the
    /// solid's velocity where the solid is no-slip.
    fn sample_pair(&self, fluid: &FluidPoint, sample: &SamplePoint) -> Vec3 {
        let f = &self.force;
        let rho = fluid.density;
        let term = f.pressure_scale * fluid.pressure / (rho * rho);
        let head = -f.gravity.dot(sample.offset);
        f.pair(
            (sample.offset, sample.relative_velocity),
            (term, f.extrapolated_term(term, rho, head)),
            (rho, rho),
            (sample.mass, sample.no_slip),
        )
    }
}

impl<K: Kernel> Physics for Wcsph<K> {
    fn name(&self) -> &'static str {
        "wcsph"
    }

    fn boundaries(&self, scene: &Scene) -> Boundaries {
        let samples = (!scene.solids.is_empty()).then(|| {
            Samples::new(
                &scene.solids,
                scene.spacing,
                scene.cell_geometry(),
                &self.planes,
                &self.force.kernel,
                scene.rest_density,
            )
        });
        let reach = self.force.kernel.support_radius() as f64;
        Boundaries {
            walls: Walls::new(scene.domain, scene.restitution, true),
            mirror: Some(MirrorWalls::new(self.planes.clone(), reach)),
            samples,
        }
    }

    fn mass(&self) -> f32 {
        self.force.mass
    }

    /// Sets the mass, and with it the strength of the cohesion.
    fn set_mass(&mut self, mass: f32) {
        self.force.mass = mass;
        let t = &self.settings;
        let walls: Vec<(Plane, f64)> = self
            .planes
            .iter()
            .map(|&p| (p, t.wall_adhesion[p.side()]))
            .collect();
        self.tension = SurfaceTension::new(
            (t.surface_tension, t.model),
            (self.force.rest_density as f64, mass as f64),
            &self.force.kernel,
            self.spacing,
            &walls,
        );
    }

    fn mass_rule(&self) -> MassRule {
        MassRule::Fixed(self.lattice_mass)
    }

    fn rest_density(&self) -> f32 {
        self.force.rest_density
    }

    fn sound_speed(&self) -> f64 {
        self.sound_speed
    }

    fn smoothing_length(&self) -> f64 {
        self.smoothing_length
    }

    fn time_step_bound(&self) -> f64 {
        let rho0 = self.force.rest_density as f64;
        self.tension
            .as_ref()
            .map_or(f64::INFINITY, |t| t.capillary_step(rho0))
    }

    fn max_density(&self) -> Option<f32> {
        Some(MAX_DENSITY_RATIO * self.force.rest_density)
    }

    fn each_pair_once(&self) -> bool {
        false
    }

    fn pressure(&self, density: f32) -> f32 {
        self.force.pressure(density)
    }

    fn density(
        &self,
        neighbors: &NeighborLists,
        positions: &[DVec3],
        boundaries: &Boundaries,
        out: &mut [f32],
    ) {
        if self.continuity.is_some() {
            return self.weigh_new(neighbors, positions, boundaries, out);
        }
        let f = &self.force;
        density::summation(neighbors, positions, f.mass, &f.kernel, boundaries, out);
        boundaries.add_density(&f.kernel, positions, out);
    }

    fn forces(
        &mut self,
        neighbors: &NeighborLists,
        input: &ForceInput<'_>,
        (boundaries, gravity): (&Boundaries, Vec3),
        peers: &mut dyn Peers,
        acceleration: &mut [Vec3],
    ) {
        self.force.gravity = gravity;
        self.stress(neighbors, input, peers);
        let tension = self.tension.as_ref().map(|t| (t, &self.stress_terms[..]));
        let pressure_terms = &mut self.pressure_terms;
        forces::momentum(
            neighbors,
            input,
            (&self.force, boundaries),
            tension,
            pressure_terms,
            acceleration,
        );
        let fluid = (input.position, input.velocity, input.density);
        boundaries.add_forces(self, fluid, acceleration);
        if let Some(t) = &self.tension {
            boundaries.add_adhesion(t, input.position, acceleration);
        }
        self.density_rate(neighbors, input, boundaries, peers);
    }

    /// `rho = max(rho + dt d rho / dt, rho0)` with the continuity density.
    ///
    /// Below `rho0` the clamped Tait equation gives no pressure, so a
    /// density there says nothing the pressure uses; but spray and an
    /// expanding splash would keep lowering it (the funnel's spray reached
    /// 0.15 `rho0` in 0.3 s), and the diffusion, which weighs each partner
    /// by its volume `m / rho_j`, then drives the fluid those particles
    /// fall back into far beyond any physical density (1.55 `rho0` at
    /// 0.32 s). Held at `rho0`, a particle that leaves the fluid keeps the
    /// volume of one at rest, as the summation density's free surface
    /// does with its pressure clamp.
    fn advance_density(&self, density: &mut [f32], dt: f64) {
        if self.continuity.is_none() {
            return;
        }
        debug_assert_eq!(density.len(), self.density_rate.len());
        let (dt, rho0) = (dt as f32, self.force.rest_density);
        density
            .par_iter_mut()
            .zip(self.density_rate.par_iter())
            .with_min_len(4096)
            .for_each(|(rho, rate)| *rho = (*rho + dt * rate).max(rho0));
    }

    fn sample_forces(&self, samples: &Samples, input: &ForceInput<'_>) -> Vec<DVec3> {
        samples.sample_forces(self, (input.position, input.velocity, input.density))
    }

    fn tension(&self) -> Option<&SurfaceTension> {
        self.tension.as_ref()
    }

    fn allocated_bytes(&self) -> usize {
        self.planes.capacity() * size_of::<Plane>()
            + self.pressure_terms.capacity() * size_of::<f32>()
            + self.stress_terms.capacity() * size_of::<Mat3>()
            + self.density_rate.capacity() * size_of::<f32>()
    }

    fn clone_box(&self) -> Box<dyn Physics> {
        Box::new(self.clone())
    }
}
