//! Consumes a validated scene and an output folder and produces a whole run:
//! the simulation advanced frame by frame, each frame written as a `.vtu`
//! and listed in the folder's `.pvd`.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::error::{Error, Result};
use crate::hash::stats::Stats;
use crate::io::series::Series;
use crate::io::vtk::{Frame, write_vtu};
use crate::io::write_atomic;
use crate::scene::{Cadence, Scene};
use crate::sim::Simulation;

/// What a finished run did.
#[derive(Clone, Debug)]
pub struct RunSummary {
    /// Particles at the start.
    pub initial_particles: usize,
    /// Particles at the end.
    pub particles: usize,
    /// Steps taken.
    pub steps: u64,
    /// Frames written.
    pub frames: u32,
    /// Particles removed through open sides.
    pub removed: u64,
    /// Wall time of the whole run, output included.
    pub wall: Duration,
    /// Wall time spent in simulation steps only.
    pub stepping: Duration,
    /// Sum over steps of the particles stepped.
    pub particle_steps: u64,
    /// The `.pvd` file written.
    pub pvd: PathBuf,
}

impl RunSummary {
    /// Particle-steps per second of wall time, output included.
    pub fn particle_steps_per_second(&self) -> f64 {
        self.particle_steps as f64 / self.wall.as_secs_f64().max(1e-12)
    }
}

/// What a run writes besides its frames.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RunOptions {
    /// Count the hash's lookups and write `NAME_hash.csv` (one row of
    /// [`Stats`] per frame) and the headline figures into each frame's
    /// field data.
    pub hash_stats: bool,
}

/// The file name of the hash statistics of a scene called `name`.
pub fn hash_stats_file_name(name: &str) -> String {
    format!("{name}_hash.csv")
}

/// The file name of frame `frame` of a scene called `name`.
pub fn frame_file_name(name: &str, frame: u32) -> String {
    format!("{name}_{frame:04}.vtu")
}

/// Runs `scene` and writes its frames into `out`, calling `on_frame(frame,
/// sim)` after each frame is written. The folder is created when missing.
///
/// A state that turns non-finite stops the run with [`Error::BlowUp`]
/// before the bad frame is written, so every frame on disk is good.
pub fn run(
    scene: &Scene,
    out: &Path,
    options: RunOptions,
    mut on_frame: impl FnMut(u32, &Simulation),
) -> Result<RunSummary> {
    let started = Instant::now();
    std::fs::create_dir_all(out).map_err(|error| Error::OutputFolder {
        path: out.to_path_buf(),
        error,
    })?;
    let mut sim = Simulation::new(scene);
    let mut hash_csv = options
        .hash_stats
        .then(|| format!("frame,time,{}\n", Stats::CSV_HEADER));
    if options.hash_stats {
        sim.count_lookups(true);
    }
    let initial_particles = sim.particles().len();
    let mut series = Series::new(out, &format!("{}.pvd", scene.name));
    let mut stepping = Duration::ZERO;
    let mut particle_steps = 0u64;
    for frame in 0..scene.frames {
        if frame > 0 {
            let t = Instant::now();
            particle_steps += advance_to_frame(&mut sim, scene, frame);
            sim.refresh_density();
            stepping += t.elapsed();
        }
        sim.check_finite()?;
        let stats = hash_csv.as_ref().map(|_| sim.hash_stats());
        write_frame(&sim, out, &scene.name, frame, stats.as_ref(), &mut series)?;
        if let (Some(csv), Some(stats)) = (hash_csv.as_mut(), &stats) {
            csv.push_str(&format!("{frame},{:.9},{}\n", sim.time(), stats.csv_row()));
            write_atomic(&out.join(hash_stats_file_name(&scene.name)), |w| {
                w.write_all(csv.as_bytes())
            })?;
        }
        on_frame(frame, &sim);
    }
    Ok(RunSummary {
        initial_particles,
        particles: sim.particles().len(),
        steps: sim.steps(),
        frames: scene.frames,
        removed: sim.removed(),
        wall: started.elapsed(),
        stepping,
        particle_steps,
        pvd: out.join(format!("{}.pvd", scene.name)),
    })
}

/// Steps `sim` until it reaches frame `frame` of the scene's cadence;
/// returns the particle-steps taken.
pub fn advance_to_frame(sim: &mut Simulation, scene: &Scene, frame: u32) -> u64 {
    let mut particle_steps = 0;
    match scene.cadence {
        Cadence::Steps(_) => {
            let target = scene.frame_step(frame).expect("a steps cadence");
            while sim.steps() < target {
                particle_steps += sim.particles().len() as u64;
                sim.step();
            }
        }
        Cadence::Interval(interval) => {
            let target = frame as f64 * interval;
            while sim.time() < target {
                particle_steps += sim.particles().len() as u64;
                sim.step_until(target);
            }
        }
    }
    particle_steps
}

/// Writes the current state as frame `frame` and lists it in `series`.
fn write_frame(
    sim: &Simulation,
    out: &Path,
    name: &str,
    frame: u32,
    stats: Option<&Stats>,
    series: &mut Series,
) -> Result<()> {
    let p = sim.particles();
    let file = frame_file_name(name, frame);
    let mut fields = vec![
        ("step", sim.steps() as f64),
        ("removed_particles", sim.removed() as f64),
        ("particle_mass", sim.mass() as f64),
    ];
    if let Some(s) = stats {
        let lookups = s.lookups.clone().unwrap_or_default();
        fields.extend([
            ("hash_cells", s.cells as f64),
            ("hash_load", s.load),
            ("hash_hit_probes_mean", lookups.hits.mean()),
            ("hash_miss_probes_mean", lookups.misses.mean()),
            ("hash_collision_rate", lookups.collision_rate()),
            ("hash_longest_cluster", s.longest_cluster as f64),
            ("hash_empty_stencil_share", lookups.empty_share()),
        ]);
    }
    write_vtu(
        &out.join(&file),
        &Frame {
            time: sim.time(),
            positions: &p.position,
            velocities: &p.velocity,
            densities: &p.density,
            ids: &p.id,
            field_data: &fields,
        },
    )?;
    series.push(sim.time(), &file)
}
