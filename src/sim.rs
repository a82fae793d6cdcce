//! Consumes a validated scene and produces its evolution: [`Simulation::step`]
//! runs the pipeline stages in data-flow order, and the frame accessors give
//! what the output stage writes.

use glam::{DVec3, Mat3, Vec3};
use rayon::prelude::*;

use crate::density;
use crate::error::{Error, Result};
use crate::forces::{self, CourseForce, ForceInput, WcsphForce};
use crate::hash::stats::{LookupCounts, Stats};
use crate::hash::{CellGeometry, SpatialHash};
use crate::integrate;
use crate::integrate::Walls;
use crate::kernel::{CourseKernel, WendlandKernel};
use crate::neighbors::{self, NeighborLists};
use crate::particles::{Particles, Scratch};
use crate::peers::{Alone, Peers};
use crate::scene::{Model, Plane, Scene, Tension, TimeStep, gravity_ramp_factor};
use crate::solids::boundary::{Boundary, BoundaryForce, BoundaryKernel, MirrorPlane};
use crate::sources::{Emitter, Sink};
use crate::tension::{SurfaceTension, stress};

/// The largest `|v|` of `vectors`, 0 for none.
fn max_norm(vectors: &[Vec3]) -> f32 {
    vectors
        .par_iter()
        .with_min_len(4096)
        .map(|v| v.length_squared())
        .reduce(|| 0.0, f32::max)
        .sqrt()
}

/// The model-specific parameters of the density and force stages.
#[derive(Clone, Debug)]
enum Physics {
    Course(CourseForce),
    Wcsph(WcsphForce),
}

impl Physics {
    /// Bytes of the reflecting walls `wcsph` mirrors the fluid across.
    fn allocated_bytes(&self) -> usize {
        match self {
            Physics::Course(_) => 0,
            Physics::Wcsph(f) => f.walls.capacity() * size_of::<crate::scene::Plane>(),
        }
    }

    fn mass(&self) -> f32 {
        match self {
            Physics::Course(f) => f.mass,
            Physics::Wcsph(f) => f.mass,
        }
    }

    fn set_gravity(&mut self, gravity: Vec3) {
        match self {
            Physics::Course(f) => f.gravity = gravity,
            Physics::Wcsph(f) => f.gravity = gravity,
        }
    }

    /// The kernel the solids' boundary samples are weighed with.
    fn boundary_kernel(&self) -> BoundaryKernel {
        match self {
            Physics::Course(f) => BoundaryKernel::Course(f.kernel),
            Physics::Wcsph(f) => BoundaryKernel::Wendland(f.kernel),
        }
    }

    /// The pair force the boundary samples push with.
    fn boundary_force(&self) -> BoundaryForce {
        match self {
            Physics::Course(f) => BoundaryForce::Course {
                kernel: f.kernel,
                stiffness: f.stiffness,
                viscosity: f.viscosity,
            },
            Physics::Wcsph(f) => BoundaryForce::Wcsph {
                kernel: f.kernel,
                sound_speed: f.sound_speed,
                alpha: f.alpha,
                pressure_scale: f.pressure_scale,
            },
        }
    }

    /// The pressure (Pa) of the model's equation of state at `density`.
    fn pressure(&self, density: f32) -> f32 {
        match self {
            Physics::Course(f) => f.stiffness * (density - f.rest_density),
            Physics::Wcsph(f) => f.pressure(density),
        }
    }

    fn set_mass(&mut self, mass: f32) {
        match self {
            Physics::Course(f) => f.mass = mass,
            Physics::Wcsph(f) => f.mass = mass,
        }
    }
}

/// The largest `wcsph` density, over `rho0`, that [`Simulation::check_physical`]
/// accepts: with `c0` ten times the fastest flow, densities stay within
/// about 1 % of `rho0`; 1.3 `rho0` means a Tait pressure of 5.3 times
/// `rho0 c0^2 / 7`, a state no flow of the model reaches.
pub const MAX_DENSITY_RATIO: f32 = 1.3;

/// The scalars of a simulation's state: its mass and its clock.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Clock {
    /// Particle mass (kg).
    pub mass: f32,
    /// Simulated time (s).
    pub time: f64,
    /// Time and step count at the last step that ended on a limit.
    pub base_time: f64,
    /// See `base_time`.
    pub base_steps: u64,
    /// Steps taken.
    pub steps: u64,
    /// The length of the last step (s).
    pub last_dt: f64,
    /// Particles removed through open sides so far.
    pub removed: u64,
    /// Particles let in by emitters so far.
    #[serde(default)]
    pub emitted: u64,
    /// The id the next emitted particle gets (ids are never reused).
    #[serde(default)]
    pub next_id: u32,
}

/// Wall time spent in each stage of [`Simulation::step`] (s), summed over
/// the steps since the simulation was built: `sparsph bench step` reports
/// the median of each. Reading the clock seven times a step costs well
/// under a microsecond; no result depends on it.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct StageTimes {
    /// Stage 1: keys and the sort into cell order.
    pub sort: f64,
    /// Stage 2: the table of occupied cells.
    pub table: f64,
    /// Stage 3: the neighbour lists.
    pub neighbors: f64,
    /// Stage 4: densities.
    pub density: f64,
    /// Stage 5: accelerations.
    pub forces: f64,
    /// Stages 6-7: leapfrog, walls and removal through open sides.
    pub integrate: f64,
}

impl StageTimes {
    /// The times of `self` less those of `earlier` (the stages of the steps
    /// in between).
    pub fn since(&self, earlier: &StageTimes) -> StageTimes {
        StageTimes {
            sort: self.sort - earlier.sort,
            table: self.table - earlier.table,
            neighbors: self.neighbors - earlier.neighbors,
            density: self.density - earlier.density,
            forces: self.forces - earlier.forces,
            integrate: self.integrate - earlier.integrate,
        }
    }
}

/// Adds the wall time since `*start` to `total` and restarts the clock.
fn lap(start: &mut std::time::Instant, total: &mut f64) {
    let now = std::time::Instant::now();
    *total += (now - *start).as_secs_f64();
    *start = now;
}

/// The neighbour-list skin of a simulation ([`Scene::skin`]): lists
/// searched with radius `h (1 + skin)` serve until some particle has moved
/// `travel` since their search. When the lists of [`SHORT_LISTS`] searches
/// in a row served a single step each (the flow is too fast for the skin to
/// save searches), the skin is dropped: the hash moves to cells for radius
/// `h` and every step searches, as with `skin = 0`, until the next frame
/// takes it up again. Frames are where a resumed run starts, so the choice
/// never depends on anything before the last frame.
#[derive(Clone, Debug)]
struct Skin {
    /// How far a particle may move before the lists expire (m,
    /// [`neighbors::skin_travel`]); 0 without a skin.
    travel: f64,
    /// Cells for the search radius `h (1 + skin)`: the scene's.
    with: CellGeometry,
    /// Cells for the search radius `h`, while the skin is dropped.
    without: CellGeometry,
    /// False while the skin is dropped.
    active: bool,
    /// Steps the current lists have served.
    served: u64,
    /// Searches in a row whose lists served a single step.
    short: u32,
    /// Particles at the last search; their positions then are in the
    /// simulation's [`Scratch`] until the next search (while the skin is
    /// active), which nothing else uses between searches.
    searched: usize,
}

/// Searches in a row whose lists each served one step after which the skin
/// is dropped (see [`Skin`]): at 26 364 particles in the moving dam break
/// the lists serve two steps on average and the skin still pays 1.3x, while
/// at 213 616 they serve 1.1 and it costs 19 %.
const SHORT_LISTS: u32 = 4;

impl Skin {
    /// True while the lists are searched with a skin and kept between
    /// searches.
    fn in_use(&self) -> bool {
        self.active && self.travel > 0.0
    }

    /// Called before each search the skin asked for (`stale`: because
    /// particles were removed): counts the searches in a row whose lists
    /// served a single step, and is true when there have been
    /// [`SHORT_LISTS`] of them, so the skin should be dropped.
    fn saves_nothing(&mut self, stale: bool) -> bool {
        if !self.in_use() || stale {
            return false;
        }
        self.short = if self.served <= 1 { self.short + 1 } else { 0 };
        self.short >= SHORT_LISTS
    }

    /// True when the lists must be searched again before the next density:
    /// always without an active skin; with one, when `stale` or some
    /// particle of `positions` has moved `travel` since their search, where
    /// it was at `searched_at` ([`Skin::searched`] of them).
    fn expired(&self, positions: &[DVec3], searched_at: &[DVec3], stale: bool) -> bool {
        let n = positions.len();
        if !self.in_use() || stale || n != self.searched || searched_at.len() != n {
            return true;
        }
        let limit = self.travel * self.travel;
        positions
            .par_iter()
            .zip(searched_at.par_iter())
            .with_min_len(4096)
            .any(|(x, x0)| (*x - *x0).length_squared() >= limit)
    }
}

/// The complete state of a simulation between two steps, everything a
/// checkpoint needs to continue exactly: the particles in their current
/// order and the clock. The hash, the lists and the densities are derived
/// from the positions and recomputed on restore, bit for bit.
#[derive(Clone, Debug, PartialEq)]
pub struct SimState {
    /// The particles, in their current (cell) order.
    pub particles: Particles,
    /// Mass and clock.
    pub clock: Clock,
}

/// A running simulation of one scene.
#[derive(Clone, Debug)]
pub struct Simulation {
    particles: Particles,
    hash: SpatialHash,
    neighbors: NeighborLists,
    /// The memory the sort permutes through, the neighbour search keeps
    /// its coordinates in and the skin the positions of the last search:
    /// one buffer for the three, which never need it at once.
    scratch: Scratch,
    /// The solids' boundary samples, when the scene has solids.
    boundary: Option<Boundary>,
    physics: Physics,
    walls: Walls,
    /// Full gravity and the time over which it ramps up ([`gravity_ramp_factor`]).
    gravity: DVec3,
    gravity_ramp: f64,
    time_step: TimeStep,
    sound_speed: f64,
    /// The length the Courant condition of `dt = "auto"` uses (m): `h` for
    /// the course model, `H / 2` for `wcsph`.
    smoothing_length: f64,
    /// The length of the last step (s): the variable-step leapfrog needs it.
    last_dt: f64,
    time: f64,
    /// Time and step count at the last step that ended on a limit: with a
    /// fixed step, `time = base_time + (steps - base_steps) * dt` exactly,
    /// without drift from summing.
    base_time: f64,
    base_steps: u64,
    steps: u64,
    /// True when `particles.density` and the hash belong to the current
    /// positions (after a frame's density refresh), so the next step can
    /// skip stages 1-3.
    density_current: bool,
    removed: u64,
    /// The scene's inflows and the lattice spacing of their layers.
    emitters: Vec<Emitter>,
    /// The scene's sinks.
    sinks: Vec<Sink>,
    spacing: f64,
    /// The support radius `h` (m): the length of an inflow's channel.
    support_radius: f64,
    /// Layers each emitter has let in: `Emitter::layers_by` of the time
    /// of the last step's end (0 before the first step).
    layers: Vec<u64>,
    /// Particles let in so far, and the next id to give.
    emitted: u64,
    next_id: u32,
    escaped: Vec<bool>,
    pressure_terms: Vec<f32>,
    /// Scratch for the surface stress terms `Pi_i / rho_i^2`.
    stress_terms: Vec<Mat3>,
    /// The scene's surface tension and the walls' adhesion, and the
    /// cohesion they give at the current mass (`wcsph`).
    tension_settings: Tension,
    tension: Option<SurfaceTension>,
    /// Whether stage 3 counts its table lookups ([`Simulation::count_lookups`]),
    /// and what the last counting pass saw.
    counting: bool,
    lookups: Option<LookupCounts>,
    times: StageTimes,
    /// The neighbour-list skin and whether it is in use.
    skin: Skin,
    /// True when the lists no longer index the particles (some were
    /// removed, or the state was changed from outside).
    lists_stale: bool,
    /// Neighbour searches (stages 1-3) so far.
    searches: u64,
}

impl Simulation {
    /// Fills the scene's bodies and sets the particle mass, unless the scene
    /// gives `mass`: the course model normalises it as the course code does
    /// (`m = 1`, densities, then `m = rho0 * sum(rho) / sum(rho^2)`, summed
    /// in `f32` in creation order); `wcsph` takes `m = rho0 / sum_j W`, the
    /// kernel sum of a particle inside the lattice, so the fluid starts at
    /// rest density (`rho0 spacing^3` would start it 3.4 % over-dense at
    /// `H = 2` spacings, under a pressure of 0.24 `rho0 c0^2`).
    pub fn new(scene: &Scene) -> Self {
        let initial = scene.initial_state();
        let particles = Particles::with_velocities(initial.velocities, initial.positions);
        let mut sim = Self::assemble(scene, particles);
        sim.next_id = sim.particles.len() as u32;
        let mass = match (scene.mass, &sim.physics) {
            (Some(m), _) => m as f32,
            // Only emitters: nothing to normalise over.
            (None, Physics::Course(_)) if sim.particles.is_empty() => {
                (scene.rest_density * scene.spacing.powi(3)) as f32
            }
            (None, Physics::Course(_)) => sim.normalised_mass(),
            (None, Physics::Wcsph(f)) => {
                (scene.rest_density / f.kernel.lattice_sum(scene.spacing)) as f32
            }
        };
        sim.set_mass(mass);
        sim.density_current = false;
        sim.refresh_density();
        sim
    }

    /// The simulation of `scene` continued from `state` (taken by
    /// [`Simulation::state`], possibly in another process): the next steps
    /// are bit for bit those the original would have taken.
    pub fn restore(scene: &Scene, state: SimState) -> Self {
        let mut sim = Self::assemble(scene, state.particles);
        let c = state.clock;
        sim.set_mass(c.mass);
        sim.time = c.time;
        sim.base_time = c.base_time;
        sim.base_steps = c.base_steps;
        sim.steps = c.steps;
        sim.last_dt = c.last_dt;
        sim.removed = c.removed;
        sim.emitted = c.emitted;
        // Checkpoints from before emitters: the next id follows the largest.
        let largest = sim.particles.id.iter().max().map_or(0, |&i| i + 1);
        sim.next_id = c.next_id.max(largest);
        if sim.steps > 0 {
            let (time, spacing) = (sim.time, sim.spacing);
            sim.layers = sim
                .emitters
                .iter()
                .map(|e| e.layers_by(time, spacing))
                .collect();
        }
        sim.refresh_density();
        sim
    }

    /// The state to continue from (see [`Simulation::restore`]).
    pub fn state(&self) -> SimState {
        SimState {
            particles: self.particles.clone(),
            clock: self.clock(),
        }
    }

    /// The scalars of the state: the mass and the clock.
    pub fn clock(&self) -> Clock {
        Clock {
            mass: self.physics.mass(),
            time: self.time,
            base_time: self.base_time,
            base_steps: self.base_steps,
            steps: self.steps,
            last_dt: self.last_dt,
            removed: self.removed,
            emitted: self.emitted,
            next_id: self.next_id,
        }
    }

    /// A simulation of `scene` holding `particles`, with unit mass, at time 0.
    fn assemble(scene: &Scene, particles: Particles) -> Self {
        let physics = match scene.model {
            Model::Course => Physics::Course(CourseForce {
                kernel: CourseKernel::new(scene.support_radius as f32),
                mass: 1.0,
                rest_density: scene.rest_density as f32,
                stiffness: scene.stiffness as f32,
                viscosity: scene.viscosity as f32,
                gravity: scene.gravity.as_vec3(),
            }),
            Model::Wcsph => Physics::Wcsph(WcsphForce {
                pressure_scale: (1.0
                    / WendlandKernel::new(scene.support_radius as f32)
                        .lattice_gradient(scene.spacing)) as f32,
                kernel: WendlandKernel::new(scene.support_radius as f32),
                mass: 1.0,
                rest_density: scene.rest_density as f32,
                sound_speed: scene.sound_speed() as f32,
                alpha: scene.alpha as f32,
                gravity: scene.gravity.as_vec3(),
                walls: scene.domain.reflecting_planes(),
            }),
        };
        let boundary = (!scene.solids.is_empty()).then(|| {
            let mirrors: Vec<MirrorPlane> = match scene.model {
                Model::Course => Vec::new(),
                Model::Wcsph => scene
                    .domain
                    .reflecting_planes()
                    .iter()
                    .map(|p| MirrorPlane {
                        axis: p.axis,
                        offset: p.offset,
                    })
                    .collect(),
            };
            Boundary::new(
                &scene.solids,
                scene.spacing,
                scene.cell_geometry(),
                &mirrors,
                physics.boundary_kernel(),
                scene.rest_density,
            )
        });
        // The course model's sums are symmetric pair by pair, so its lists
        // hold each pair once and the sums add each pair to both sides
        // (`NeighborLists::scatter`); `wcsph` adds mirror images, boundary
        // terms and surface tension per particle, over whole lists.
        let mut neighbors = NeighborLists::default();
        neighbors.set_each_pair_once(scene.model == Model::Course);
        Simulation {
            particles,
            hash: SpatialHash::new(scene.cell_geometry(), scene.hash),
            neighbors,
            scratch: Scratch::default(),
            boundary,
            physics,
            walls: Walls::new(scene.domain, scene.restitution, scene.model == Model::Wcsph),
            gravity: scene.gravity,
            gravity_ramp: scene.gravity_ramp,
            time_step: scene.time_step,
            sound_speed: scene.sound_speed(),
            smoothing_length: match scene.model {
                Model::Course => scene.support_radius,
                Model::Wcsph => 0.5 * scene.support_radius,
            },
            last_dt: 0.0,
            time: 0.0,
            base_time: 0.0,
            base_steps: 0,
            steps: 0,
            density_current: false,
            removed: 0,
            emitters: scene.emitters.clone(),
            sinks: scene.sinks.clone(),
            spacing: scene.spacing,
            support_radius: scene.support_radius,
            layers: vec![0; scene.emitters.len()],
            emitted: 0,
            next_id: 0,
            escaped: Vec::new(),
            pressure_terms: Vec::new(),
            stress_terms: Vec::new(),
            tension_settings: scene.tension.clone(),
            tension: None,
            counting: false,
            lookups: None,
            times: StageTimes::default(),
            skin: Skin {
                travel: neighbors::skin_travel(scene.support_radius, scene.skin),
                with: scene.cell_geometry(),
                without: scene.cell_geometry_for(scene.support_radius),
                active: true,
                served: 0,
                short: 0,
                searched: 0,
            },
            lists_stale: true,
            searches: 0,
        }
    }

    /// Sets the particle mass, and with it the strength of the cohesion.
    fn set_mass(&mut self, mass: f32) {
        self.physics.set_mass(mass);
        let Physics::Wcsph(f) = &self.physics else {
            return;
        };
        let t = &self.tension_settings;
        let walls: Vec<(Plane, f64)> = f
            .walls
            .iter()
            .map(|&p| (p, t.wall_adhesion[2 * p.axis + usize::from(p.inward < 0.0)]))
            .collect();
        self.tension = SurfaceTension::new(
            (t.surface_tension, t.model),
            f.rest_density as f64,
            mass as f64,
            f.kernel.support_radius as f64,
            self.spacing,
            &walls,
        );
    }

    /// The course's mass normalisation, over the fluid alone (the boundary
    /// samples' share of the density does not scale with the mass).
    fn normalised_mass(&mut self) -> f32 {
        self.physics.set_mass(1.0);
        let boundary = self.boundary.take();
        self.refresh_density();
        self.boundary = boundary;
        self.density_current = false;
        let mut by_id = vec![0.0f32; self.particles.len()];
        for (&id, &rho) in self.particles.id.iter().zip(&self.particles.density) {
            by_id[id as usize] = rho;
        }
        let (sum, sum_sq) = by_id
            .iter()
            .fold((0.0f32, 0.0f32), |(s, s2), &r| (s + r, s2 + r * r));
        let Physics::Course(f) = &self.physics else {
            unreachable!("only the course model normalises the mass")
        };
        f.rest_density * sum / sum_sq
    }

    /// Advances the state by one time step:
    /// 1. sort: every particle's cell key, then a radix sort into cell order
    ///    (every field moves, through `Particles::permute`);
    /// 2. hash: the table of occupied cells and their particle ranges;
    /// 3. neighbours: each particle's list, from the 27 (or 8) cells around
    ///    it;
    /// 4. density: the poly6 sum over the lists;
    /// 5. forces: pressure, viscosity and gravity over the lists;
    /// 6. integrate: the leapfrog (its start step the first time), then the
    ///    walls;
    /// 7. remove the particles that left through open sides or entered a
    ///    sink;
    /// 8. let in the layers of the emitters that are due.
    ///
    /// With a neighbour-list skin ([`Scene::skin`]) stages 1-3 run only
    /// when the lists have expired (some particle moved half the skin since
    /// their search, or particles were removed) and at every frame; in
    /// between, the particles keep their order and the density and force
    /// sums skip the listed pairs that are not closer than `h`. A skin that
    /// saves no searches is dropped until the next frame (see `Skin`).
    ///
    /// Stages 1-4 are skipped when a frame already ran them at these
    /// positions ([`Simulation::refresh_density`]). The step length follows
    /// the scene's [`TimeStep`] rule.
    pub fn step(&mut self) {
        self.step_until(f64::INFINITY);
    }

    /// Like [`Simulation::step`], but shortens the step so that it does not
    /// pass time `limit` (s); a step that reaches it ends exactly on it.
    pub fn step_until(&mut self, limit: f64) {
        self.step_with(limit, &mut Alone);
    }

    /// Like [`Simulation::step_until`], for a simulation of which `peers`
    /// hold the other parts: the step asks them where it must agree or
    /// trade particles ([`Peers`]).
    pub fn step_with(&mut self, limit: f64, peers: &mut impl Peers) {
        if !self.density_current {
            let clock = std::time::Instant::now();
            let positions = &self.particles.position;
            let searched_at = self.scratch.view::<DVec3>(self.skin.searched);
            let local = self.skin.expired(positions, searched_at, self.lists_stale);
            let expired = peers.any(local);
            // Deciding whether to search is part of the neighbour stage.
            self.times.neighbors += clock.elapsed().as_secs_f64();
            if expired {
                if self.skin.saves_nothing(self.lists_stale) {
                    self.skin.active = false;
                    self.hash.set_geometry(self.skin.without);
                    // The positions of the last search took 24 bytes a
                    // particle; without them the scratch needs 12. The
                    // skin's lists (1.3 times the pairs) would be replaced
                    // by the search anyway: given back first, they stay out
                    // of the full sort's peak.
                    self.scratch.release();
                    self.neighbors.release();
                }
                self.search(peers);
            } else if let Some(boundary) = self.boundary.as_mut().filter(|b| b.moves()) {
                // Moving solids: their samples move every step, so their
                // lists are searched every step (the fluid's are kept).
                boundary.move_to(self.time);
                boundary.search(&self.particles.position);
            }
            self.compute_density(peers);
        }
        self.skin.served += 1;
        let mut clock = std::time::Instant::now();
        self.compute_forces(peers);
        self.drive_inflow();
        peers.share_acceleration(&mut self.particles.acceleration);
        lap(&mut clock, &mut self.times.forces);
        let escaped = self.integrate(limit, peers) + self.mark_sunk();
        self.remove_escaped(escaped, peers);
        self.emit(peers);
        lap(&mut clock, &mut self.times.integrate);
    }

    /// Neighbour searches (sort, table and lists) so far: one per step and
    /// frame without a skin, fewer with one.
    pub fn searches(&self) -> u64 {
        self.searches
    }

    /// The wall time spent in each stage so far.
    pub fn stage_times(&self) -> StageTimes {
        self.times
    }

    /// The step the scene's rule allows in the current state (s).
    pub fn stable_time_step(&self) -> f64 {
        self.stable_time_step_with(&mut Alone)
    }

    /// [`Simulation::stable_time_step`] over the particles of all `peers`.
    fn stable_time_step_with(&self, peers: &mut impl Peers) -> f64 {
        match self.time_step {
            TimeStep::Fixed(dt) => dt,
            TimeStep::Auto { cfl } => {
                let h = self.smoothing_length;
                // The inflow's speed counts before its first layer is in.
                let inflow = self.emitters.iter().map(|e| e.speed).fold(0.0, f64::max);
                let p = &self.particles;
                let local = [
                    max_norm(&p.velocity) as f64,
                    max_norm(&p.acceleration) as f64,
                ];
                let [v_max, a_max] = peers.max(local);
                let v_max = v_max.max(inflow);
                let courant = cfl * h / (self.sound_speed + v_max);
                let force = if a_max > 0.0 {
                    cfl * (h / a_max).sqrt()
                } else {
                    f64::INFINITY
                };
                let capillary = match (&self.tension, &self.physics) {
                    (Some(t), Physics::Wcsph(f)) => t.capillary_step(f.rest_density as f64),
                    _ => f64::INFINITY,
                };
                courant.min(force).min(capillary)
            }
        }
    }

    /// Runs stages 1-4 of [`Simulation::step`] at the current positions, so
    /// that [`Simulation::particles`] holds their densities (what a frame
    /// shows). Does nothing when they are current already. The lists are
    /// always searched again here, skin or not: a run resumed from a
    /// frame's checkpoint (which searches at restore) then takes exactly
    /// the steps of the run that wrote it.
    pub fn refresh_density(&mut self) {
        self.refresh_density_with(&mut Alone);
    }

    /// [`Simulation::refresh_density`] for a simulation of which `peers`
    /// hold the other parts (see [`Simulation::step_with`]).
    pub fn refresh_density_with(&mut self, peers: &mut impl Peers) {
        if self.density_current {
            return;
        }
        self.skin.short = 0;
        if !self.skin.active {
            self.skin.active = true;
            self.hash.set_geometry(self.skin.with);
        }
        self.search(peers);
        self.compute_density(peers);
    }

    /// Stages 1-3: sort, table, neighbour lists (counting the lookups when
    /// asked; the choice is made once per pass, not per lookup).
    fn search(&mut self, peers: &mut impl Peers) {
        let mut clock = std::time::Instant::now();
        peers.gather(&mut self.particles, self.hash.geometry());
        self.hash
            .sort_through(&mut self.particles, &mut self.scratch);
        peers.index(&self.particles);
        lap(&mut clock, &mut self.times.sort);
        self.hash.build();
        lap(&mut clock, &mut self.times.table);
        if self.counting {
            let counts = self.neighbors.rebuild_counting_through(
                &self.hash,
                &self.particles.position,
                &mut self.scratch,
            );
            self.lookups = Some(counts);
        } else {
            self.neighbors
                .rebuild_through(&self.hash, &self.particles.position, &mut self.scratch);
        }
        if let Some(boundary) = &mut self.boundary {
            if boundary.moves() {
                boundary.move_to(self.time);
            }
            boundary.search(&self.particles.position);
        }
        if self.skin.in_use() {
            let n = self.particles.len();
            self.scratch
                .slice::<DVec3>(n)
                .copy_from_slice(&self.particles.position);
            self.skin.searched = n;
        }
        self.skin.served = 0;
        self.lists_stale = false;
        self.searches += 1;
        lap(&mut clock, &mut self.times.neighbors);
    }

    /// Makes stage 3 count every table lookup from now on (for
    /// [`Simulation::hash_stats`]), or stop counting.
    /// Turning it on reruns stages 1-4 at the current positions (which
    /// changes nothing but the counts), so the current state has them too.
    pub fn count_lookups(&mut self, on: bool) {
        self.counting = on;
        self.lookups = None;
        if on {
            self.density_current = false;
            self.refresh_density();
        }
    }

    /// The statistics of the spatial hash as the last stage 2 built it,
    /// with the lookups of the last stage 3 when they were counted.
    pub fn hash_stats(&self) -> Stats {
        Stats::scan(&self.hash, self.lookups.clone())
    }

    fn compute_density(&mut self, peers: &mut impl Peers) {
        let clock = std::time::Instant::now();
        let p = &mut self.particles;
        match &self.physics {
            Physics::Course(f) => density::compute(
                &self.neighbors,
                &p.position,
                f.mass,
                &f.kernel,
                &mut p.density,
            ),
            Physics::Wcsph(f) => density::summation(
                &self.neighbors,
                &p.position,
                f.mass,
                &f.kernel,
                &f.walls,
                &mut p.density,
            ),
        }
        if let Some(boundary) = &self.boundary {
            let kernel = self.physics.boundary_kernel();
            boundary.add_density(&p.position, kernel, &mut p.density);
        }
        peers.share_density(&mut p.density);
        self.density_current = true;
        self.times.density += clock.elapsed().as_secs_f64();
    }

    fn compute_forces(&mut self, peers: &mut impl Peers) {
        let ramp = gravity_ramp_factor(self.time, self.gravity_ramp);
        self.physics.set_gravity((self.gravity * ramp).as_vec3());
        self.compute_stress(peers);
        let p = &mut self.particles;
        let input = ForceInput {
            position: &p.position,
            velocity: &p.velocity,
            density: &p.density,
        };
        match &self.physics {
            Physics::Course(f) => forces::compute(&self.neighbors, &input, f, &mut p.acceleration),
            Physics::Wcsph(f) => forces::wcsph(
                &self.neighbors,
                &input,
                f,
                self.tension.as_ref().map(|t| (t, &self.stress_terms[..])),
                &mut self.pressure_terms,
                &mut p.acceleration,
            ),
        }
        if let Some(boundary) = &self.boundary {
            let physics = &self.physics;
            boundary.add_forces(
                &p.position,
                &p.velocity,
                &p.density,
                &physics.boundary_force(),
                &mut p.acceleration,
                |rho| physics.pressure(rho),
            );
            if let Some(t) = &self.tension {
                boundary.add_adhesion(&p.position, t, &mut p.acceleration);
            }
        }
    }

    /// With surface tension: every particle's surface stress term, the
    /// copies' from their owners.
    fn compute_stress(&mut self, peers: &mut impl Peers) {
        let (Some(t), Physics::Wcsph(f)) = (&self.tension, &self.physics) else {
            return;
        };
        let Some(sigma) = t.stress_coefficient() else {
            return;
        };
        let p = &self.particles;
        stress::terms(
            &self.neighbors,
            &p.position,
            &p.density,
            f.mass,
            &f.kernel,
            sigma,
            &mut self.stress_terms,
        );
        peers.share_stress(&mut self.stress_terms);
    }

    /// Stage 6: the leapfrog and the walls; returns how many particles
    /// crossed an open side (marked in `self.escaped`).
    fn integrate(&mut self, limit: f64, peers: &mut impl Peers) -> usize {
        let mut dt = self.stable_time_step_with(peers);
        // Within a part in 10^9 of the limit, end on it: a frame interval
        // that is a multiple of `dt` must not leave a sliver of a step.
        let reaches = self.time + dt * (1.0 + 1e-9) >= limit;
        if reaches {
            dt = limit - self.time;
        }
        let escaped = if self.steps == 0 {
            integrate::leapfrog_start(&mut self.particles, dt, &self.walls, &mut self.escaped)
        } else {
            let last = self.last_dt;
            integrate::leapfrog_step(
                &mut self.particles,
                last,
                dt,
                &self.walls,
                &mut self.escaped,
            )
        };
        self.steps += 1;
        self.last_dt = dt;
        self.time = match self.time_step {
            _ if reaches => {
                self.base_time = limit;
                self.base_steps = self.steps;
                limit
            }
            TimeStep::Fixed(fixed) => {
                self.base_time + (self.steps - self.base_steps) as f64 * fixed
            }
            TimeStep::Auto { .. } => self.time + dt,
        };
        self.density_current = false;
        escaped
    }

    /// Stage 7, for sinks: marks the particles inside a sink (and not marked
    /// already by the walls) for removal with the escaped ones; returns how
    /// many.
    fn mark_sunk(&mut self) -> usize {
        if self.sinks.is_empty() {
            return 0;
        }
        let sinks = &self.sinks;
        self.escaped
            .par_iter_mut()
            .zip(self.particles.position.par_iter())
            .with_min_len(4096)
            .map(|(e, x)| {
                let sunk = !*e && sinks.iter().any(|s| s.contains(*x));
                *e |= sunk;
                sunk as usize
            })
            .sum()
    }

    /// Stage 7: removes the `escaped` particles marked by [`Simulation::integrate`]
    /// and [`Simulation::mark_sunk`] and counts those of all `peers`.
    fn remove_escaped(&mut self, escaped: usize, peers: &mut impl Peers) {
        let owned = match escaped {
            0 => 0,
            _ => peers.owned_marked(&self.escaped, &self.particles.id),
        };
        if escaped > 0 {
            let keep: Vec<bool> = self.escaped.iter().map(|&e| !e).collect();
            self.particles.retain(&keep);
        }
        // A copy leaves with its owner, so any removal anywhere removed an owned particle.
        let removed = peers.sum(owned);
        self.removed += removed;
        self.lists_stale |= removed > 0;
    }

    /// Stage 5, for emitters: the particles in an inflow's channel (one
    /// support radius downstream of its opening, [`Emitter::drives`]) feel
    /// gravity alone, so the fluid ahead cannot push them back into the
    /// next layer and they leave the channel on the ballistic path they
    /// entered on.
    fn drive_inflow(&mut self) {
        if self.emitters.is_empty() {
            return;
        }
        let (time, buffer) = (self.time, self.support_radius);
        let gravity = (self.gravity * gravity_ramp_factor(self.time, self.gravity_ramp)).as_vec3();
        let emitters = &self.emitters;
        let p = &mut self.particles;
        p.position
            .par_iter()
            .zip(p.acceleration.par_iter_mut())
            .with_min_len(4096)
            .for_each(|(x, a)| {
                if emitters.iter().any(|e| e.drives(*x, time, buffer)) {
                    *a = gravity;
                }
            });
    }

    /// Stage 8: lets in the layers whose crossing time each emitter has
    /// passed since the last step, each advected from the opening by the
    /// inflow speed for the time since its crossing, with fresh ids (of
    /// which this process keeps the particles it owns among `peers`).
    fn emit(&mut self, peers: &mut impl Peers) {
        for (e, done) in self.emitters.iter().zip(&mut self.layers) {
            let due = e.layers_by(self.time, self.spacing);
            if *done >= due {
                continue;
            }
            let layer = e.layer(self.spacing);
            let velocity = (e.normal * e.speed).as_vec3();
            for k in *done..due {
                let travel = e.speed * (self.time - e.crossing(k, self.spacing));
                let (mut points, mut ids) = (Vec::new(), Vec::new());
                for (&p, id) in layer.iter().zip(self.next_id..) {
                    let x = p + e.normal * travel;
                    if peers.owns(x) {
                        points.push(x);
                        ids.push(id);
                    }
                }
                self.particles.extend(&points, velocity, &ids);
                self.next_id += layer.len() as u32;
                self.emitted += layer.len() as u64;
            }
            *done = due;
            self.lists_stale = true;
        }
    }

    /// Particles let in by emitters so far.
    pub fn emitted(&self) -> u64 {
        self.emitted
    }

    /// Checks that every position, velocity (and its square) and density is
    /// finite; names the first particle that is not.
    pub fn check_finite(&self) -> Result<()> {
        let p = &self.particles;
        let fail = |i: usize, quantity: &'static str, value: String| Error::BlowUp {
            step: self.steps,
            time: self.time,
            id: p.id[i],
            quantity,
            value,
        };
        if let Some(i) = p.position.iter().position(|x| !x.is_finite()) {
            return Err(fail(i, "position", p.position[i].to_string()));
        }
        // A speed whose square overflows `f32` (above 1.8e19 m/s) is a
        // blow-up too: it poisons every sum it enters.
        if let Some(i) = p
            .velocity
            .iter()
            .position(|v| !v.length_squared().is_finite())
        {
            return Err(fail(i, "velocity", p.velocity[i].to_string()));
        }
        if let Some(i) = p.density.iter().position(|d| !d.is_finite()) {
            return Err(fail(i, "density", p.density[i].to_string()));
        }
        Ok(())
    }

    /// Checks [`Simulation::check_finite`], then that the state is one the
    /// model describes: no speed beyond the speed of sound `c0` (weakly
    /// compressible SPH holds for speeds well below it) and, for `wcsph`,
    /// no density above [`MAX_DENSITY_RATIO`] `rho0` (the Tait pressure
    /// there is several times `rho0 c0^2 / 7`). Names the first offending
    /// particle.
    pub fn check_physical(&self) -> Result<()> {
        self.check_finite()?;
        let p = &self.particles;
        let fail = |i: usize, quantity, value, limit| Error::Unphysical {
            step: self.steps,
            time: self.time,
            id: p.id[i],
            quantity,
            value,
            limit,
            hint: "The time step or the spacing is likely too coarse for the flow: try \
                   `dt = \"auto\"` or a smaller `dt`, a smaller `h`, or a larger `c0` (`k` for \
                   the course model)",
        };
        let c0 = self.sound_speed as f32;
        if let Some(i) = p.velocity.iter().position(|v| v.length() > c0) {
            let value = format!("{} m/s", p.velocity[i].length());
            return Err(fail(
                i,
                "speed",
                value,
                format!("the speed of sound {c0} m/s"),
            ));
        }
        if let Physics::Wcsph(f) = &self.physics {
            let limit = MAX_DENSITY_RATIO * f.rest_density;
            if let Some(i) = p.density.iter().position(|&d| d > limit) {
                let value = format!("{} kg/m^3", p.density[i]);
                let bound = format!("{MAX_DENSITY_RATIO} rho0 = {limit} kg/m^3");
                return Err(fail(i, "density", value, bound));
            }
        }
        Ok(())
    }

    /// The particles, in their current (cell) order.
    pub fn particles(&self) -> &Particles {
        &self.particles
    }

    /// Mutable access to the particles, for tests and tools that set up
    /// special states. Marks densities as stale.
    pub fn particles_mut(&mut self) -> &mut Particles {
        self.density_current = false;
        self.lists_stale = true;
        &mut self.particles
    }

    /// The neighbour lists as the last stage 3 built them.
    pub fn neighbors(&self) -> &NeighborLists {
        &self.neighbors
    }

    /// The spatial hash as the last stage 2 built it.
    pub fn hash(&self) -> &SpatialHash {
        &self.hash
    }

    /// Particle mass (kg).
    pub fn mass(&self) -> f32 {
        self.physics.mass()
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Particles removed through open sides so far.
    pub fn removed(&self) -> u64 {
        self.removed
    }

    /// Mass-weighted centre of the particles (m).
    pub fn centre_of_mass(&self) -> DVec3 {
        let p = &self.particles.position;
        p.iter().sum::<DVec3>() / p.len().max(1) as f64
    }

    /// Total momentum (kg m/s).
    pub fn momentum(&self) -> DVec3 {
        self.particles
            .velocity
            .iter()
            .map(|v| v.as_dvec3())
            .sum::<DVec3>()
            * self.physics.mass() as f64
    }

    /// Every particle's pressure (Pa), in cell order, from the model's
    /// equation of state: `k (rho - rho0)` for the course model, the
    /// clamped Tait equation ([`WcsphForce::pressure`]) for `wcsph`.
    pub fn pressures(&self) -> Vec<f32> {
        let rho = &self.particles.density;
        rho.par_iter().map(|&r| self.physics.pressure(r)).collect()
    }

    /// The cohesion of a `wcsph` scene with surface tension.
    pub fn tension(&self) -> Option<&SurfaceTension> {
        self.tension.as_ref()
    }

    /// The solids' boundary samples, when the scene has solids.
    pub fn boundary(&self) -> Option<&Boundary> {
        self.boundary.as_ref()
    }

    /// The force (N) the fluid exerts on each boundary sample
    /// ([`Boundary::sample_forces`]) at the densities held now; empty
    /// without solids.
    pub fn sample_forces(&self) -> Vec<DVec3> {
        let Some(boundary) = &self.boundary else {
            return Vec::new();
        };
        let p = &self.particles;
        let physics = &self.physics;
        boundary.sample_forces(
            &p.position,
            &p.velocity,
            &p.density,
            &physics.boundary_force(),
            physics.mass(),
            |rho| physics.pressure(rho),
        )
    }

    /// Kinetic energy (J).
    pub fn kinetic_energy(&self) -> f64 {
        let m = self.physics.mass() as f64;
        0.5 * m
            * self
                .particles
                .velocity
                .iter()
                .map(|v| v.as_dvec3().length_squared())
                .sum::<f64>()
    }

    /// Largest speed (m/s).
    pub fn max_speed(&self) -> f32 {
        max_norm(&self.particles.velocity)
    }

    /// Bytes held by the particle state, the hash and every per-step buffer.
    pub fn allocated_bytes(&self) -> usize {
        self.particles.allocated_bytes()
            + self.hash.allocated_bytes()
            + self.neighbors.allocated_bytes()
            + self.scratch.allocated_bytes()
            + self.escaped.capacity() * size_of::<bool>()
            + self.pressure_terms.capacity() * size_of::<f32>()
            + self.stress_terms.capacity() * size_of::<Mat3>()
            + self.boundary.as_ref().map_or(0, Boundary::allocated_bytes)
            + self.physics.allocated_bytes()
    }
}
