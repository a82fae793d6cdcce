//! Consumes a validated scene and produces its evolution: [`Simulation::step`]
//! runs the pipeline stages in data-flow order (the hash, the neighbour
//! lists, the model's density and forces with its boundaries, the leapfrog,
//! the sources), and the frame accessors give what the output stage writes.

pub mod memory;
mod skin;
#[cfg(test)]
mod tests;
mod times;

use glam::{DVec3, Vec3};
use rayon::prelude::*;

use crate::boundary::{Boundaries, Boundary, Samples};
use crate::error::{Error, Result};
use crate::hash::SpatialHash;
use crate::hash::stats::{LookupCounts, Stats};
use crate::integrate;
use crate::neighbors::NeighborLists;
use crate::particles::{Particles, Scratch};
use crate::peers::{Alone, Peers};
use crate::physics::{self, ForceInput, MassRule, Physics};
use crate::scene::{Scene, TimeStep, gravity_ramp_factor};
use crate::sources::Sources;
use crate::tension::SurfaceTension;
pub use skin::SHORT_LISTS;
use skin::Skin;
pub use times::StageTimes;
use times::lap;

/// The largest `|v|` of `vectors`, 0 for none.
fn max_norm(vectors: &[Vec3]) -> f32 {
    vectors
        .par_iter()
        .with_min_len(4096)
        .map(|v| v.length_squared())
        .reduce(|| 0.0, f32::max)
        .sqrt()
}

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

/// The complete state of a simulation between two steps, everything a
/// checkpoint needs to continue exactly: the particles in their current
/// order and the clock. The hash and the lists are derived from the
/// positions and recomputed on restore, bit for bit, and so are the
/// densities of a model that sums them; a model that integrates them
/// (`wcsph`'s continuity density) continues from the densities held.
#[derive(Clone, Debug, PartialEq)]
pub struct SimState {
    /// The particles, in their current (cell) order.
    pub particles: Particles,
    /// Mass and clock.
    pub clock: Clock,
}

/// Where a simulation is in time: its clock but the mass.
#[derive(Clone, Copy, Debug, Default)]
struct Progress {
    time: f64,
    /// Time and step count at the last step that ended on a limit: with a
    /// fixed step, `time = base_time + (steps - base_steps) * dt` exactly,
    /// without drift from summing.
    base_time: f64,
    base_steps: u64,
    steps: u64,
    /// The length of the last step (s): the variable-step leapfrog needs it.
    last_dt: f64,
    /// Particles removed through open sides and sinks so far.
    removed: u64,
}

/// What stage 3 keeps between searches, and how it counts.
#[derive(Clone, Debug)]
struct SearchState {
    /// The neighbour-list skin and whether it is in use.
    skin: Skin,
    /// True when the lists no longer index the particles (some were
    /// removed or let in, or the state was changed from outside).
    stale: bool,
    /// True when `particles.density` and the hash belong to the current
    /// positions (after a frame's density refresh), so the next step can
    /// skip stages 1-4.
    density_current: bool,
    /// Neighbour searches (stages 1-3) so far.
    searches: u64,
    /// Whether stage 3 counts its table lookups ([`Simulation::count_lookups`]),
    /// and what the last counting pass saw.
    counting: bool,
    lookups: Option<LookupCounts>,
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
    /// The model: its density and force stages, its parameters and scratch.
    physics: Box<dyn Physics>,
    /// The domain's walls, their mirror images and the solids' samples.
    boundaries: Boundaries,
    /// The emitters and sinks.
    sources: Sources,
    /// Full gravity and the time over which it ramps up ([`gravity_ramp_factor`]).
    gravity: DVec3,
    gravity_ramp: f64,
    time_step: TimeStep,
    progress: Progress,
    search: SearchState,
    /// Stage 6's marks of the particles to remove.
    escaped: Vec<bool>,
    times: StageTimes,
}

impl Simulation {
    /// Fills the scene's bodies and sets the particle mass, unless the scene
    /// gives `mass`, by the model's rule ([`MassRule`]): the course model
    /// normalises it as the course code does, `wcsph` takes `m = rho0 /
    /// sum_j W`, the kernel sum of a particle inside the lattice, so the
    /// fluid starts at rest density (`rho0 spacing^3` would start it 3.4 %
    /// over-dense at `H = 2` spacings with Wendland C2).
    pub fn new(scene: &Scene) -> Self {
        let initial = scene.initial_state();
        let particles = Particles::with_velocities(initial.velocities, initial.positions);
        let mut sim = Self::assemble(scene, particles);
        sim.sources.next_id = sim.particles.len() as u32;
        let mass = match (scene.mass, sim.physics.mass_rule()) {
            (Some(m), _) => m as f32,
            (None, MassRule::Fixed(m)) => m,
            // Only emitters: nothing to normalise over.
            (None, MassRule::Normalised) if sim.particles.is_empty() => {
                (scene.rest_density * scene.spacing.powi(3)) as f32
            }
            (None, MassRule::Normalised) => sim.normalised_mass(),
        };
        sim.physics.set_mass(mass);
        sim.search.density_current = false;
        sim.refresh_density();
        sim
    }

    /// The simulation of `scene` continued from `state` (taken by
    /// [`Simulation::state`], possibly in another process): the next steps
    /// are bit for bit those the original would have taken.
    pub fn restore(scene: &Scene, state: SimState) -> Self {
        let mut sim = Self::assemble(scene, state.particles);
        let c = state.clock;
        sim.physics.set_mass(c.mass);
        sim.progress = Progress {
            time: c.time,
            base_time: c.base_time,
            base_steps: c.base_steps,
            steps: c.steps,
            last_dt: c.last_dt,
            removed: c.removed,
        };
        sim.sources.emitted = c.emitted;
        // Checkpoints from before emitters: the next id follows the largest.
        let largest = sim.particles.id.iter().max().map_or(0, |&i| i + 1);
        sim.sources.next_id = c.next_id.max(largest);
        if sim.progress.steps > 0 {
            sim.sources.restore(c.time);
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
        let p = &self.progress;
        Clock {
            mass: self.physics.mass(),
            time: p.time,
            base_time: p.base_time,
            base_steps: p.base_steps,
            steps: p.steps,
            last_dt: p.last_dt,
            removed: p.removed,
            emitted: self.sources.emitted,
            next_id: self.sources.next_id,
        }
    }

    /// A simulation of `scene` holding `particles`, with unit mass, at time 0.
    fn assemble(scene: &Scene, particles: Particles) -> Self {
        let physics = physics::build(scene);
        let boundaries = physics.boundaries(scene);
        // The course model's sums are symmetric pair by pair, so its lists
        // hold each pair once and the sums add each pair to both sides
        // (`NeighborLists::scatter`); `wcsph` adds mirror images, boundary
        // terms and surface tension per particle, over whole lists.
        let mut neighbors = NeighborLists::default();
        neighbors.set_each_pair_once(physics.each_pair_once());
        Simulation {
            particles,
            hash: SpatialHash::new(scene.cell_geometry(), scene.hash),
            neighbors,
            scratch: Scratch::default(),
            physics,
            boundaries,
            sources: Sources::new(
                &scene.emitters,
                &scene.sinks,
                scene.spacing,
                scene.support_radius,
            ),
            gravity: scene.gravity,
            gravity_ramp: scene.gravity_ramp,
            time_step: scene.time_step,
            progress: Progress::default(),
            search: SearchState {
                skin: Skin::new(scene),
                stale: true,
                density_current: false,
                searches: 0,
                counting: false,
                lookups: None,
            },
            escaped: Vec::new(),
            times: StageTimes::default(),
        }
    }

    /// The course's mass normalisation, over the fluid alone (the boundary
    /// samples' share of the density does not scale with the mass).
    fn normalised_mass(&mut self) -> f32 {
        self.physics.set_mass(1.0);
        let samples = self.boundaries.samples.take();
        self.refresh_density();
        self.boundaries.samples = samples;
        self.search.density_current = false;
        let mut by_id = vec![0.0f32; self.particles.len()];
        for (&id, &rho) in self.particles.id.iter().zip(&self.particles.density) {
            by_id[id as usize] = rho;
        }
        let (sum, sum_sq) = by_id
            .iter()
            .fold((0.0f32, 0.0f32), |(s, s2), &r| (s + r, s2 + r * r));
        self.physics.rest_density() * sum / sum_sq
    }

    /// Advances the state by one time step:
    /// 1. sort: every particle's cell key, then a radix sort into cell order
    ///    (every field moves, through `Particles::permute`);
    /// 2. hash: the table of occupied cells and their particle ranges;
    /// 3. neighbours: each particle's list, from the 27 (or 8) cells around
    ///    it, and the boundaries' points near each particle;
    /// 4. density: the model's sum over the lists, the boundaries' share
    ///    included;
    /// 5. forces: the model's pressure, viscosity, surface tension and
    ///    gravity over the lists, the boundaries' share included; the
    ///    inflows' channels feel gravity alone;
    /// 6. integrate: the leapfrog (its start step the first time), then the
    ///    walls, and the densities of a model that integrates them;
    /// 7. remove the particles that left through open sides or entered a
    ///    sink;
    /// 8. let in the layers of the emitters that are due.
    ///
    /// With a neighbour-list skin ([`Scene::skin`]) stages 1-3 run only
    /// when the lists have expired (some particle moved half the skin since
    /// their search, or particles were removed) and at every frame; in
    /// between, the particles keep their order and the density and force
    /// sums skip the listed pairs that are not closer than `h`. A skin that
    /// saves no searches is dropped until the next frame.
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
    /// trade particles ([`Peers`]). The stages of [`Simulation::step`]:
    pub fn step_with(&mut self, limit: f64, peers: &mut impl Peers) {
        if !self.search.density_current {
            self.search_when_expired(peers); // 1-3
            self.compute_density(peers); // 4
        }
        self.compute_forces(peers); // 5
        let escaped = self.integrate(limit, peers); // 6
        self.remove_escaped(escaped, peers); // 7
        self.emit(peers); // 8
    }

    /// Stages 1-3 when the lists have expired; else, with moving solids,
    /// their samples' search alone (their samples move every step; the
    /// fluid's lists are kept).
    fn search_when_expired(&mut self, peers: &mut impl Peers) {
        let clock = std::time::Instant::now();
        let s = &mut self.search;
        let searched_at = self.scratch.view::<DVec3>(s.skin.searched);
        let local = s
            .skin
            .expired(&self.particles.position, searched_at, s.stale);
        let expired = peers.any(local);
        // Deciding whether to search is part of the neighbour stage.
        self.times.neighbors += clock.elapsed().as_secs_f64();
        if !expired {
            if self.boundaries.moves() {
                self.boundaries
                    .search(&self.particles.position, self.progress.time);
            }
            return;
        }
        if s.skin.saves_nothing(s.stale) {
            s.skin.active = false;
            self.hash.set_geometry(s.skin.without);
            // The positions of the last search took 24 bytes a particle;
            // without them the scratch needs 12. The skin's lists (1.3
            // times the pairs) would be replaced by the search anyway:
            // given back first, they stay out of the full sort's peak.
            self.scratch.release();
            self.neighbors.release();
        }
        self.search(peers);
    }

    /// Neighbour searches (sort, table and lists) so far: one per step and
    /// frame without a skin, fewer with one.
    pub fn searches(&self) -> u64 {
        self.search.searches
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
                let h = self.physics.smoothing_length();
                let p = &self.particles;
                let local = [
                    max_norm(&p.velocity) as f64,
                    max_norm(&p.acceleration) as f64,
                ];
                let [v_max, a_max] = peers.max(local);
                // The inflow's speed counts before its first layer is in.
                let v_max = v_max.max(self.sources.fastest_inflow());
                let courant = cfl * h / (self.physics.sound_speed() + v_max);
                let force = if a_max > 0.0 {
                    cfl * (h / a_max).sqrt()
                } else {
                    f64::INFINITY
                };
                courant.min(force).min(self.physics.time_step_bound())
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
        if self.search.density_current {
            return;
        }
        let skin = &mut self.search.skin;
        skin.short = 0;
        if !skin.active {
            skin.active = true;
            self.hash.set_geometry(skin.with);
        }
        self.search(peers);
        self.compute_density(peers);
    }

    /// Stages 1-3: sort, table, neighbour lists (counting the lookups when
    /// asked; the choice is made once per pass, not per lookup), and the
    /// boundaries' search.
    fn search(&mut self, peers: &mut impl Peers) {
        let mut clock = std::time::Instant::now();
        peers.gather(&mut self.particles, self.hash.geometry());
        self.hash
            .sort_through(&mut self.particles, &mut self.scratch);
        peers.index(&self.particles);
        lap(&mut clock, &mut self.times.sort);
        self.hash.build();
        lap(&mut clock, &mut self.times.table);
        let positions = &self.particles.position;
        if self.search.counting {
            let counts =
                self.neighbors
                    .rebuild_counting_through(&self.hash, positions, &mut self.scratch);
            self.search.lookups = Some(counts);
        } else {
            self.neighbors
                .rebuild_through(&self.hash, positions, &mut self.scratch);
        }
        self.boundaries.search(positions, self.progress.time);
        let s = &mut self.search;
        if s.skin.in_use() {
            let n = positions.len();
            self.scratch.slice::<DVec3>(n).copy_from_slice(positions);
            s.skin.searched = n;
        }
        s.skin.served = 0;
        s.stale = false;
        s.searches += 1;
        lap(&mut clock, &mut self.times.neighbors);
    }

    /// Makes stage 3 count every table lookup from now on (for
    /// [`Simulation::hash_stats`]), or stop counting.
    /// Turning it on reruns stages 1-4 at the current positions (which
    /// changes nothing but the counts), so the current state has them too.
    pub fn count_lookups(&mut self, on: bool) {
        self.search.counting = on;
        self.search.lookups = None;
        if on {
            self.search.density_current = false;
            self.refresh_density();
        }
    }

    /// The statistics of the spatial hash as the last stage 2 built it,
    /// with the lookups of the last stage 3 when they were counted.
    pub fn hash_stats(&self) -> Stats {
        Stats::scan(&self.hash, self.search.lookups.clone())
    }

    /// Stage 4: the model's densities, the copies' from their owners.
    fn compute_density(&mut self, peers: &mut impl Peers) {
        let clock = std::time::Instant::now();
        let p = &mut self.particles;
        self.physics.density(
            &self.neighbors,
            &p.position,
            &self.boundaries,
            &mut p.density,
        );
        peers.share_density(&mut p.density);
        self.search.density_current = true;
        self.times.density += clock.elapsed().as_secs_f64();
    }

    /// Stage 5: the model's accelerations, the inflows' channels driven,
    /// the copies' from their owners.
    fn compute_forces(&mut self, peers: &mut impl Peers) {
        self.search.skin.served += 1;
        let clock = std::time::Instant::now();
        let time = self.progress.time;
        let gravity = (self.gravity * gravity_ramp_factor(time, self.gravity_ramp)).as_vec3();
        let p = &mut self.particles;
        let input = ForceInput {
            position: &p.position,
            velocity: &p.velocity,
            density: &p.density,
        };
        let boundaries = (&self.boundaries, gravity);
        self.physics.forces(
            &self.neighbors,
            &input,
            boundaries,
            peers,
            &mut p.acceleration,
        );
        self.sources
            .drive(&p.position, &mut p.acceleration, time, gravity);
        peers.share_acceleration(&mut p.acceleration);
        self.times.forces += clock.elapsed().as_secs_f64();
    }

    /// Stage 6: the leapfrog and the walls; returns how many particles
    /// crossed an open side (marked in `self.escaped`) or entered a sink.
    fn integrate(&mut self, limit: f64, peers: &mut impl Peers) -> usize {
        let clock = std::time::Instant::now();
        let mut dt = self.stable_time_step_with(peers);
        let p = &mut self.progress;
        // Within a part in 10^9 of the limit, end on it: a frame interval
        // that is a multiple of `dt` must not leave a sliver of a step.
        let reaches = p.time + dt * (1.0 + 1e-9) >= limit;
        if reaches {
            dt = limit - p.time;
        }
        let walls = &self.boundaries.walls;
        let escaped = if p.steps == 0 {
            integrate::leapfrog_start(&mut self.particles, dt, walls, &mut self.escaped)
        } else {
            let last = p.last_dt;
            integrate::leapfrog_step(&mut self.particles, last, dt, walls, &mut self.escaped)
        };
        self.physics
            .advance_density(&mut self.particles.density, dt);
        p.steps += 1;
        p.last_dt = dt;
        p.time = match self.time_step {
            _ if reaches => {
                p.base_time = limit;
                p.base_steps = p.steps;
                limit
            }
            TimeStep::Fixed(fixed) => p.base_time + (p.steps - p.base_steps) as f64 * fixed,
            TimeStep::Auto { .. } => p.time + dt,
        };
        self.search.density_current = false;
        let sunk = self
            .sources
            .mark_sunk(&mut self.escaped, &self.particles.position);
        self.times.integrate += clock.elapsed().as_secs_f64();
        escaped + sunk
    }

    /// Stage 7: removes the `escaped` particles marked by
    /// [`Simulation::integrate`] and counts those of all `peers`.
    fn remove_escaped(&mut self, escaped: usize, peers: &mut impl Peers) {
        let clock = std::time::Instant::now();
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
        self.progress.removed += removed;
        self.search.stale |= removed > 0;
        self.times.integrate += clock.elapsed().as_secs_f64();
    }

    /// Stage 8: the emitters' layers that are due.
    fn emit(&mut self, peers: &mut impl Peers) {
        let clock = std::time::Instant::now();
        let time = self.progress.time;
        self.search.stale |= self.sources.emit(&mut self.particles, time, peers);
        self.times.integrate += clock.elapsed().as_secs_f64();
    }
}

/// What the output stage and the checks read.
impl Simulation {
    /// Checks that every position, velocity (and its square) and density is
    /// finite; names the first particle that is not.
    pub fn check_finite(&self) -> Result<()> {
        let p = &self.particles;
        let fail = |i: usize, quantity: &'static str, value: String| Error::BlowUp {
            step: self.progress.steps,
            time: self.progress.time,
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
    /// compressible SPH holds for speeds well below it) and no density above
    /// the model's largest ([`Physics::max_density`]; for `wcsph` the Tait
    /// pressure there is several times `rho0 c0^2 / 7`). Names the first
    /// offending particle.
    pub fn check_physical(&self) -> Result<()> {
        self.check_finite()?;
        let p = &self.particles;
        let fail = |i: usize, quantity, value, limit| Error::Unphysical {
            step: self.progress.steps,
            time: self.progress.time,
            id: p.id[i],
            quantity,
            value,
            limit,
            hint: "The time step or the spacing is likely too coarse for the flow: try \
                   `dt = \"auto\"` or a smaller `dt`, a smaller `h`, or a larger `c0` (`k` for \
                   the course model)",
        };
        let c0 = self.physics.sound_speed() as f32;
        if let Some(i) = p.velocity.iter().position(|v| v.length() > c0) {
            let value = format!("{} m/s", p.velocity[i].length());
            return Err(fail(
                i,
                "speed",
                value,
                format!("the speed of sound {c0} m/s"),
            ));
        }
        if let Some(limit) = self.physics.max_density()
            && let Some(i) = p.density.iter().position(|&d| d > limit)
        {
            let value = format!("{} kg/m^3", p.density[i]);
            let ratio = limit / self.physics.rest_density();
            let bound = format!("{ratio} rho0 = {limit} kg/m^3");
            return Err(fail(i, "density", value, bound));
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
        self.search.density_current = false;
        self.search.stale = true;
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

    /// The model.
    pub fn physics(&self) -> &dyn Physics {
        self.physics.as_ref()
    }

    /// Particle mass (kg).
    pub fn mass(&self) -> f32 {
        self.physics.mass()
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.progress.time
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.progress.steps
    }

    /// Particles removed through open sides and sinks so far.
    pub fn removed(&self) -> u64 {
        self.progress.removed
    }

    /// Particles let in by emitters so far.
    pub fn emitted(&self) -> u64 {
        self.sources.emitted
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
    /// clamped Tait equation for `wcsph`.
    pub fn pressures(&self) -> Vec<f32> {
        let rho = &self.particles.density;
        let physics = self.physics.as_ref();
        rho.par_iter().map(|&r| physics.pressure(r)).collect()
    }

    /// The surface tension of a `wcsph` scene that has one.
    pub fn tension(&self) -> Option<&SurfaceTension> {
        self.physics.tension()
    }

    /// The solids' boundary samples, when the scene has solids.
    pub fn samples(&self) -> Option<&Samples> {
        self.boundaries.samples.as_ref()
    }

    /// The force (N) the fluid exerts on each boundary sample
    /// ([`Samples::sample_forces`]) at the densities held now; empty
    /// without solids.
    pub fn sample_forces(&self) -> Vec<DVec3> {
        let Some(samples) = &self.boundaries.samples else {
            return Vec::new();
        };
        let p = &self.particles;
        let input = ForceInput {
            position: &p.position,
            velocity: &p.velocity,
            density: &p.density,
        };
        self.physics.sample_forces(samples, &input)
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
            + self.boundaries.allocated_bytes()
            + size_of_val(self.physics.as_ref())
            + self.physics.allocated_bytes()
    }
}
