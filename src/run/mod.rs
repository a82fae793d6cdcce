//! Consumes a validated scene and an output folder and produces a whole run:
//! the simulation advanced frame by frame, each frame written as a `.vtu`
//! (or a piece per rank and a `.pvtu`) and listed in the folder's `.pvd`,
//! with hash statistics, surfaces, the probes' readings
//! (`NAME_probes.csv`) and checkpoints to resume from. One frame
//! loop (`drive`) runs one process and the ranks of a distributed run
//! alike: they differ only behind [`Peers`].

mod checkpoints;
mod files;
mod output;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::error::{Error, Result};
use crate::hash::stats::Stats;
use crate::io::OutputOptions;
use crate::io::series::Series;
use crate::peers::{Alone, Peers, Ranks};
use crate::probes::{self, Log};
use crate::scene::{Cadence, Scene};
use crate::sim::Simulation;
use crate::sim::memory::MemoryEstimate;
use crate::surface::{self, folder::SurfaceSeries};
pub(crate) use checkpoints::{agree, agree_on, extend, newest_checkpoint};
pub(crate) use files::prepare_folder;
pub use files::{
    frame_file_name, hash_stats_file_name, moving_solids_file_name, parallel_frame_file_name,
    piece_file_name, probes_file_name, solids_file_name,
};

/// What a finished run did (over every rank of a distributed run).
#[derive(Clone, Debug)]
pub struct RunSummary {
    /// Particles at the start.
    pub initial_particles: u64,
    /// Particles at the end.
    pub particles: u64,
    /// Steps taken.
    pub steps: u64,
    /// Neighbour searches of this run (sort, table, lists): one per step and
    /// frame without a skin, fewer with one.
    pub searches: u64,
    /// Frames written.
    pub frames: u32,
    /// Particles removed through open sides and sinks.
    pub removed: u64,
    /// Particles let in by emitters.
    pub emitted: u64,
    /// Wall time of the whole run, output included.
    pub wall: Duration,
    /// Wall time spent in simulation steps only.
    pub stepping: Duration,
    /// Sum over steps of the particles stepped.
    pub particle_steps: u64,
    /// The `.pvd` file written.
    pub pvd: PathBuf,
    /// Checkpoints passed over when resuming, with the reason.
    pub skipped_checkpoints: Vec<String>,
    /// Wall time spent reconstructing and writing surfaces (`surface`).
    pub surfacing: Duration,
    /// Processes that ran it.
    pub ranks: usize,
    /// Particles this process owned at the end (`particles` for one).
    pub owned: u64,
}

impl RunSummary {
    /// Particle-steps per second of wall time, output included.
    pub fn particle_steps_per_second(&self) -> f64 {
        self.particle_steps as f64 / self.wall.as_secs_f64().max(1e-12)
    }
}

/// How a run is driven: its output options (recorded in checkpoints) and
/// the checkpoint cadence.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RunSettings {
    /// What is written besides the frames.
    pub options: OutputOptions,
    /// A checkpoint after every this many frames (frame 0 included); 0 for
    /// none. The two newest are kept.
    pub checkpoint_every: u32,
    /// Write into a folder that holds files sparsph did not write.
    pub force: bool,
}

impl Default for RunSettings {
    fn default() -> Self {
        RunSettings {
            options: OutputOptions::default(),
            checkpoint_every: DEFAULT_CHECKPOINT_EVERY,
            force: false,
        }
    }
}

/// Frames between checkpoints unless told otherwise.
pub const DEFAULT_CHECKPOINT_EVERY: u32 = 10;

/// Runs `scene` and writes its frames into `out`, calling `on_frame(frame,
/// sim)` after each frame is written. The folder is created when missing;
/// one that holds files sparsph did not write is refused
/// ([`Error::ForeignFiles`]) unless `settings.force`.
///
/// A state that turns non-finite stops the run with [`Error::BlowUp`], and
/// one that leaves the model's range with [`Error::Unphysical`], before the
/// bad frame is written, so every frame on disk is good, and
/// the last checkpoint stays.
pub fn run(
    scene: &Scene,
    out: &Path,
    settings: &RunSettings,
    on_frame: impl FnMut(u32, &Simulation),
) -> Result<RunSummary> {
    let started = Instant::now();
    let output = start(scene, out, settings, &mut Alone)?;
    let mut sim = Simulation::new(scene);
    if settings.options.hash_stats {
        sim.count_lookups(true);
    }
    let run = Run {
        scene,
        out,
        settings,
    };
    drive(&run, sim, &mut Alone, (0, output, started), on_frame)
}

/// Prepares `out` for a new run of `scene` (rank 0 of several does it for
/// all) and opens the run's collections: the folder made ready and the
/// static solids written.
pub(crate) fn start(
    scene: &Scene,
    out: &Path,
    settings: &RunSettings,
    peers: &mut impl Ranks,
) -> Result<Output> {
    if settings.options.surface {
        surface::require()?;
    }
    let memory = MemoryEstimate::of(scene).check(scene, crate::os::available_memory());
    agree(peers, memory)?;
    let root = peers.rank() == 0;
    let mut series = Series::new(out, &format!("{}.pvd", scene.name));
    let prepared = match root {
        true => std::fs::create_dir_all(out)
            .map_err(|error| Error::OutputFolder {
                path: out.to_path_buf(),
                error,
            })
            .and_then(|()| prepare_folder(out, &scene.name, settings.force))
            .and_then(|()| output::write_solids(scene, out, &mut series))
            .and_then(|()| match scene.probes.is_empty() {
                true => Ok(None),
                false => {
                    Log::create(&out.join(probes_file_name(&scene.name)), &scene.probes).map(Some)
                }
            }),
        false => Ok(None),
    };
    let probes = agree_on(peers, prepared)?;
    let options = settings.options;
    Ok(Output {
        probes,
        series,
        hash_csv: (options.hash_stats && root)
            .then(|| format!("frame,time,{}\n", Stats::CSV_HEADER)),
        surfaces: (options.surface && root).then(|| SurfaceSeries::new(out, &scene.name)),
        skipped: Vec::new(),
    })
}

/// Continues the run whose output folder is `out` from its newest valid
/// checkpoint, with the settings the checkpoint recorded (the scene as
/// resolved, frames, cadence, output options), and writes the remaining
/// frames. `frames` extends the run to that many frames (a finished run
/// too: its last frame has a checkpoint); the frames are those of a run of
/// that many frames from the start. When `scene` is given the checkpoint
/// must belong to it (but for its frame count). Invalid
/// checkpoints are passed over for older ones and listed in
/// [`RunSummary::skipped_checkpoints`]; with none valid the error names
/// the newest.
pub fn resume(
    out: &Path,
    scene: Option<&Scene>,
    frames: Option<u32>,
    on_frame: impl FnMut(u32, &Simulation),
) -> Result<RunSummary> {
    let started = Instant::now();
    let resumed = Resumed::read(out, scene, frames, &mut Alone)?;
    let mut sim = Simulation::restore(&resumed.scene, resumed.state.clone());
    if resumed.settings.options.hash_stats {
        sim.count_lookups(true);
    }
    let output = resumed.output(out, &mut Alone)?;
    let run = Run {
        scene: &resumed.scene,
        out,
        settings: &resumed.settings,
    };
    drive(
        &run,
        sim,
        &mut Alone,
        (resumed.frame + 1, output, started),
        on_frame,
    )
}

/// A checkpoint chosen to resume from, read on every process alike.
pub(crate) struct Resumed {
    /// The scene as the checkpoint recorded it (extended to `frames`).
    pub scene: Scene,
    /// The settings it recorded.
    pub settings: RunSettings,
    /// Its frame.
    pub frame: u32,
    /// The state to restore.
    pub state: crate::sim::SimState,
    /// Checkpoints passed over, with the reason.
    pub skipped: Vec<String>,
}

impl Resumed {
    /// The newest valid checkpoint in `out` (of `scene`, when given),
    /// extended to `frames`; every process of `peers` agrees on it.
    pub(crate) fn read(
        out: &Path,
        scene: Option<&Scene>,
        frames: Option<u32>,
        peers: &mut impl Ranks,
    ) -> Result<Resumed> {
        let chosen = newest_checkpoint(out, scene).and_then(|(c, skipped)| {
            let mut header = c.header;
            if let Some(frames) = frames {
                extend(&mut header.scene, frames, out)?;
            }
            Ok((header, c.state, skipped))
        });
        let (header, state, skipped) = agree_on(peers, chosen)?;
        if header.options.surface {
            surface::require()?;
        }
        Ok(Resumed {
            settings: RunSettings {
                options: header.options,
                checkpoint_every: header.checkpoint_every,
                force: true,
            },
            frame: header.frame,
            scene: header.scene,
            state,
            skipped: skipped.iter().map(|e| e.to_string()).collect(),
        })
    }

    /// The run's collections as they stood at the checkpoint's frame,
    /// restored by rank 0 (the only one that writes them), with the static
    /// solids written again and the temporaries of an interrupted write
    /// removed.
    pub(crate) fn output(&self, out: &Path, peers: &mut impl Ranks) -> Result<Output> {
        let (scene, frame) = (&self.scene, self.frame);
        let options = self.settings.options;
        let restored = match peers.rank() {
            0 => checkpoints::restored_output(out, scene, (frame, self.state.clock.time), options),
            _ => Ok(Output {
                probes: None,
                series: Series::new(out, &format!("{}.pvd", scene.name)),
                hash_csv: None,
                surfaces: None,
                skipped: Vec::new(),
            }),
        };
        let mut output = agree_on(peers, restored)?;
        output.skipped = self.skipped.clone();
        Ok(output)
    }
}

/// What a run appends to as it goes (rank 0 alone writes them).
pub(crate) struct Output {
    /// The probes file, when the scene has probes.
    probes: Option<Log>,
    series: Series,
    hash_csv: Option<String>,
    /// The surfaces' collection, when they are reconstructed.
    surfaces: Option<SurfaceSeries>,
    /// Checkpoints passed over when resuming, with the reason.
    skipped: Vec<String>,
}

/// What a run writes where, and how.
pub(crate) struct Run<'a> {
    pub scene: &'a Scene,
    pub out: &'a Path,
    pub settings: &'a RunSettings,
}

/// The frame loop: writes frames `first..scene.frames` of `sim` (which is
/// at frame `first`, or at frame `first - 1` when resuming, or holds this
/// rank's part after planning), each with its statistics, surface and
/// checkpoint as the settings ask, calling `on_frame` after each. The
/// scene's probes are read at frame 0 (after its densities are summed)
/// and after each step they fall due ([`crate::probes::Probes::due`]),
/// and their rows flushed at every frame before anything else is checked
/// or written, so a run that fails keeps them.
pub(crate) fn drive(
    run: &Run<'_>,
    mut sim: Simulation,
    peers: &mut impl Peers,
    (first, mut output, started): (u32, Output, Instant),
    mut on_frame: impl FnMut(u32, &Simulation),
) -> Result<RunSummary> {
    let scene = run.scene;
    let initial_particles = own_count(&sim, peers);
    let initial_particles = peers.sum(initial_particles);
    let mut searches = sim.searches();
    let (mut stepping, mut surfacing) = (Duration::ZERO, Duration::ZERO);
    let mut particle_steps = 0u64;
    for frame in first..scene.frames {
        let t = Instant::now();
        let log = &mut output.probes;
        if frame > 0 {
            particle_steps +=
                advance_to_frame_observed(&mut sim, scene, frame, peers, |sim, peers, before| {
                    if !scene.probes.is_empty() && scene.probes.due(before, sim.time()) {
                        record(sim, scene, peers, log);
                    }
                });
        }
        sim.refresh_density_with(peers);
        if frame == 0 && !scene.probes.is_empty() {
            record(&sim, scene, peers, log);
        }
        let flushed = log.as_mut().map_or(Ok(()), Log::flush);
        stepping += t.elapsed();
        agree(peers, flushed)?;
        if frame == first {
            // The searches of planning and of the first frame are not the run's.
            searches = sim.searches();
        }
        agree(peers, sim.check_physical())?;
        surfacing += write_outputs(run, &sim, peers, frame, &mut output)?;
        on_frame(frame, &sim);
    }
    let owned = own_count(&sim, peers);
    let particles = peers.sum(owned);
    Ok(RunSummary {
        initial_particles,
        particles,
        steps: sim.steps(),
        searches: sim.searches() - searches,
        frames: scene.frames,
        removed: sim.removed(),
        emitted: sim.emitted(),
        wall: started.elapsed(),
        stepping,
        particle_steps: peers.sum(particle_steps),
        pvd: output.series.path(),
        skipped_checkpoints: output.skipped,
        surfacing,
        ranks: peers.size(),
        owned,
    })
}

/// Writes everything frame `frame` of the run asks for: the particles, the
/// hash statistics, the surface and the checkpoint; returns the time the
/// surface took.
fn write_outputs(
    run: &Run<'_>,
    sim: &Simulation,
    peers: &mut impl Peers,
    frame: u32,
    output: &mut Output,
) -> Result<Duration> {
    let (scene, out, settings) = (run.scene, run.out, run.settings);
    let stats = settings
        .options
        .hash_stats
        .then(|| output::hash_stats(sim, peers));
    let place = (scene, out);
    let parts = output::write_frame(
        sim,
        peers,
        place,
        (frame, stats.as_ref()),
        &mut output.series,
    )?;
    let t = Instant::now();
    if settings.options.surface {
        let beside = [output.series.statics(), &parts].concat();
        output::write_frame_surface(sim, peers, place, (frame, beside), output)?;
    }
    let surfacing = t.elapsed();
    if let (Some(csv), Some(stats)) = (output.hash_csv.as_mut(), &stats) {
        output::write_hash_row(place, (frame, sim.time(), stats), csv)?;
    }
    let last = frame + 1 == scene.frames;
    let every = settings.checkpoint_every;
    if every > 0 && (frame.is_multiple_of(every) || last) {
        let written = checkpoints::write(sim, peers, (scene, out, settings), frame);
        agree(peers, written)?;
    }
    Ok(surfacing)
}

/// Reads the scene's probes in `sim` on every process and appends the row
/// to `log` (rank 0's).
fn record(sim: &Simulation, scene: &Scene, peers: &mut impl Peers, log: &mut Option<Log>) {
    if let (Some(reading), Some(log)) = (probes::read(sim, scene, peers), log.as_mut()) {
        log.record(&reading);
    }
}

/// The particles this process owns (copies not counted).
fn own_count(sim: &Simulation, peers: &impl Peers) -> u64 {
    let p = sim.particles();
    p.id.iter().filter(|&&id| !peers.is_copy(id)).count() as u64
}

/// Steps `sim` until it reaches frame `frame` of the scene's cadence;
/// returns the particle-steps taken. Stops early, after the step that made
/// a velocity non-finite (a cheap check each step), so a blow-up is
/// reported at once rather than at the frame.
pub fn advance_to_frame(sim: &mut Simulation, scene: &Scene, frame: u32) -> u64 {
    advance_to_frame_with(sim, scene, frame, &mut Alone)
}

/// [`advance_to_frame`] for a simulation of which `peers` hold the other
/// parts: the particle-steps are this part's; the early stop is everyone's.
pub fn advance_to_frame_with(
    sim: &mut Simulation,
    scene: &Scene,
    frame: u32,
    peers: &mut impl Peers,
) -> u64 {
    advance_to_frame_observed(sim, scene, frame, peers, |_, _, _| {})
}

/// [`advance_to_frame_with`], calling `observe(sim, peers, before)` after
/// each step (`before` the time it started at), before the check for a
/// blow-up. `observe` may read the state and talk to the peers but must
/// not change the simulation.
pub fn advance_to_frame_observed<P: Peers>(
    sim: &mut Simulation,
    scene: &Scene,
    frame: u32,
    peers: &mut P,
    mut observe: impl FnMut(&Simulation, &mut P, f64),
) -> u64 {
    let mut particle_steps = 0;
    let (steps, limit) = frame_end(scene, frame);
    while sim.steps() < steps && sim.time() < limit {
        particle_steps += sim.particles().len() as u64;
        let before = sim.time();
        sim.step_with(limit, peers);
        observe(sim, peers, before);
        if peers.any(!sim.max_speed().is_finite()) {
            break;
        }
    }
    particle_steps
}

/// Where frame `frame` of `scene` ends: its step count, or its time (which a
/// step may not pass); the other is unbounded.
pub fn frame_end(scene: &Scene, frame: u32) -> (u64, f64) {
    match scene.cadence {
        Cadence::Steps(_) => (
            scene.frame_step(frame).expect("a steps cadence"),
            f64::INFINITY,
        ),
        Cadence::Interval(interval) => (u64::MAX, frame as f64 * interval),
    }
}
