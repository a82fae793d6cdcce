//! Consumes a scene's `[[probe]]` and `[[gauge]]` entries and a running
//! simulation (its positions, ids and densities after a step, and the
//! model's equation of state and kernel) and produces what the probes read:
//! the pressure at each probe, the free-surface height at each gauge, the
//! probes' moving averages, and the rows of the run's `NAME_probes.csv`.
//!
//! - [`pressure`]: the fluid's pressure carried to a point (Adami, Hu &
//!   Adams 2012, eq. 27), with the dry rule;
//! - [`gauge`]: the height of the fluid's body above a gauge's foot;
//! - [`filter`]: the trailing, time-weighted moving average;
//! - [`csv`]: the file's columns, its rows, and reading it back (the log a
//!   run appends to, truncated and replayed on resume).
//!
//! A reading is a function of the particles alone, summed in particle-id
//! order: the same on any number of threads, and over ranks, where each
//! rank sends the terms of the particles it owns (never its copies) to rank
//! 0 ([`Peers::gather_to_root`]), which sorts them by id and sums them as
//! one process does. Reading changes nothing in the simulation, so a run
//! with probes takes exactly the steps of the run without.

pub mod csv;
pub mod filter;
pub mod gauge;
pub mod pressure;

use glam::DVec3;

use crate::io::wire::Wire;
use crate::kernel::{CourseKernel, Kernel, KernelVisitor};
use crate::peers::Peers;
pub use crate::scene::{Gauge, Probe, Probes};
use crate::scene::{Model, Scene, gravity_ramp_factor};
use crate::sim::Simulation;
pub use csv::{Log, ProbeTable};
pub use filter::MovingAverage;
pub use gauge::in_body;
pub use pressure::DRY_VOLUME;

/// What the probes and gauges read at one time.
#[derive(Clone, Debug, PartialEq)]
pub struct Reading {
    /// Simulated time (s).
    pub time: f64,
    /// Each probe's pressure (Pa), in the scene's order; 0 when dry.
    pub pressure: Vec<f64>,
    /// Each gauge's height of the free surface above its foot (m).
    pub height: Vec<f64>,
}

/// Reads `scene`'s probes and gauges in `sim` as it stands (after a step:
/// the positions that step reached and the densities its stage 4 summed,
/// one step before them, or, with `wcsph`'s continuity density, those it
/// integrated to; after a frame's refresh, the densities of those
/// positions). Every process of `peers` calls it at the same time; rank 0
/// gets the reading, the others `None`.
pub fn read(sim: &Simulation, scene: &Scene, peers: &mut impl Peers) -> Option<Reading> {
    let probes = &scene.probes;
    let mut message = Vec::new();
    let terms = with_kernel(scene, Terms { sim, scene, peers });
    for t in &terms {
        t.put(&mut message);
    }
    let up = -scene.gravity.normalize_or_zero();
    let points = gauge::column_points(sim, &probes.gauges, up, scene.spacing, peers);
    let mut gauge_message = Vec::new();
    for p in &points {
        p.put(&mut gauge_message);
    }
    let mut framed = (terms.len() as u64).to_le_bytes().to_vec();
    framed.extend_from_slice(&message);
    framed.extend_from_slice(&gauge_message);
    let all = peers.gather_to_root(framed)?;
    let (mut terms, mut points) = (Vec::new(), Vec::new());
    for bytes in &all {
        let n = u64::get(bytes) as usize;
        let rest = &bytes[8..];
        let (t, g) = rest.split_at(n * pressure::Term::BYTES);
        terms.extend(
            t.chunks_exact(pressure::Term::BYTES)
                .map(pressure::Term::get),
        );
        points.extend(g.chunks_exact(gauge::Point::BYTES).map(gauge::Point::get));
    }
    Some(Reading {
        time: sim.time(),
        pressure: pressure::reduce(&mut terms, probes.probes.len()),
        height: gauge::heights(&mut points, &probes.gauges, up, scene.spacing),
    })
}

/// Runs `visitor` with the kernel `scene`'s model sums its density with:
/// poly6 for the course model, the chosen kernel for `wcsph`.
fn with_kernel<V: KernelVisitor>(scene: &Scene, visitor: V) -> V::Output {
    let support = scene.support_radius as f32;
    match &scene.model {
        Model::Course(_) => visitor.visit(CourseKernel::new(support)),
        Model::Wcsph(params) => params.kernel.visit(support, visitor),
    }
}

/// [`read`]'s visit of the model's kernel: this process's pressure terms.
struct Terms<'a, P> {
    sim: &'a Simulation,
    scene: &'a Scene,
    peers: &'a P,
}

impl<P: Peers> KernelVisitor for Terms<'_, P> {
    type Output = Vec<pressure::Term>;

    fn visit<K: Kernel>(self, kernel: K) -> Self::Output {
        let (sim, scene) = (self.sim, self.scene);
        let gravity = scene.gravity * gravity_ramp_factor(sim.time(), scene.gravity_ramp);
        let positions: Vec<DVec3> = scene.probes.probes.iter().map(|p| p.position).collect();
        let mut terms = pressure::terms(sim, &kernel, gravity, &positions);
        terms.retain(|t| !self.peers.is_copy(t.id));
        terms
    }
}
