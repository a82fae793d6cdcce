//! Consumes a scene and produces timing and memory figures of full
//! simulation steps (no output), for `sparsph bench step` and the
//! benchmarks: median step time, particle-steps per second, allocated bytes
//! and peak resident memory per particle.

use std::time::Instant;

use crate::scene::Scene;
use crate::sim::Simulation;

/// What `sparsph bench step` measured.
#[derive(Clone, Debug, serde::Serialize)]
pub struct StepReport {
    /// Scene name.
    pub scene: String,
    /// Particles at the start of the timed steps.
    pub particles: usize,
    /// Worker threads.
    pub threads: usize,
    /// Timed steps.
    pub steps: usize,
    /// Median wall time of one step (s).
    pub step_s: f64,
    /// Fastest step (s).
    pub min_step_s: f64,
    /// `particles / step_s`.
    pub particle_steps_per_s: f64,
    /// Bytes the simulation holds (state, hash, per-step buffers).
    pub allocated_bytes: usize,
    /// `allocated_bytes / particles`.
    pub allocated_bytes_per_particle: f64,
    /// Peak resident memory of the whole process (bytes), where the system
    /// tells it (Linux `VmHWM`).
    pub peak_rss_bytes: Option<u64>,
    /// Occupied cells of the hash.
    pub cells: usize,
    /// Capacity of the cell table.
    pub table_capacity: usize,
    /// Volume of the domain (m^3).
    pub domain_volume: f64,
}

/// Peak resident memory of this process (bytes), from `/proc/self/status`.
pub fn peak_rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Builds the simulation, takes `warmup` untimed steps, then times `steps`
/// single steps.
pub fn bench_steps(scene: &Scene, warmup: usize, steps: usize) -> StepReport {
    let mut sim = Simulation::new(scene);
    for _ in 0..warmup {
        sim.step();
    }
    let particles = sim.particles().len();
    let mut times: Vec<f64> = (0..steps.max(1))
        .map(|_| {
            let t = Instant::now();
            sim.step();
            t.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    let step_s = times[times.len() / 2];
    let allocated = sim.allocated_bytes();
    StepReport {
        scene: scene.name.clone(),
        particles,
        threads: rayon::current_num_threads(),
        steps: times.len(),
        step_s,
        min_step_s: times[0],
        particle_steps_per_s: particles as f64 / step_s,
        allocated_bytes: allocated,
        allocated_bytes_per_particle: allocated as f64 / particles.max(1) as f64,
        peak_rss_bytes: peak_rss_bytes(),
        cells: sim.hash().cells().len(),
        table_capacity: sim.hash().table().capacity(),
        domain_volume: (scene.domain.max - scene.domain.min).element_product(),
    }
}
