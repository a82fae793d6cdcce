//! Consumes a scene, an output folder and the ranks of a distributed run
//! ([`Comm`]) and produces the run: every rank builds the scene, keeps the
//! particles of its territory and steps them with its halo ([`Rank`]);
//! each writes its piece of every frame (`NAME_FFFF_rR.vtu`), and rank 0
//! the parallel file listing them (`NAME_FFFF.pvtu`) and the `.pvd` listing
//! those, so that ParaView opens the run as it opens one of one process.
//! Checkpoints are one ordinary checkpoint file per rank and a manifest
//! rank 0 writes last, so a run resumes on any number of processes.

use std::path::Path;
use std::time::Instant;

use super::comm::Comm;
use super::halo::{Rank, Traffic};
use super::partition::Curve;
use super::territory::Territory;
use super::wire::Wire;
use crate::error::{Error, Result};
use crate::io::OutputOptions;
use crate::io::checkpoint::{
    self,
    manifest::{Manifest, Piece},
};
use crate::io::series::Series;
use crate::io::vtk::{Frame, write_pvtu, write_vtu};
use crate::run::{
    advance_to_frame_with, extend, frame_fields, newest_checkpoint, parallel_frame_file_name,
    piece_file_name, prepare_folder, prune_checkpoints, remove_temporaries, restored_series,
    write_moving_solids, write_solids,
};
use crate::scene::Scene;
use crate::sim::Simulation;

/// How a distributed run is driven.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RankedSettings {
    /// The curve the territories follow.
    pub curve: Curve,
    /// Write into a folder that holds files sparsph did not write.
    pub force: bool,
    /// A checkpoint after every this many frames (frame 0 included; 0 for
    /// none): a piece per rank and a manifest.
    pub checkpoint_every: u32,
}

/// What a finished distributed run did, as one rank saw it.
#[derive(Clone, Debug)]
pub struct RankedSummary {
    /// Ranks.
    pub ranks: usize,
    /// Particles of all ranks at the end.
    pub particles: u64,
    /// Particles this rank owned at the end, and copies it held.
    pub owned: usize,
    /// Halo copies held at the end.
    pub copies: usize,
    /// Steps taken.
    pub steps: u64,
    /// Neighbour searches.
    pub searches: u64,
    /// Frames written.
    pub frames: u32,
    /// Particles removed and let in, over all ranks.
    pub removed: u64,
    /// See `removed`.
    pub emitted: u64,
    /// What this rank sent.
    pub traffic: Traffic,
    /// Particle bytes (migrations, copies, refreshes) all ranks sent, and
    /// the most one rank sent.
    pub particle_bytes: u64,
    /// See `particle_bytes`.
    pub most_particle_bytes: u64,
    /// Wall time of the whole run.
    pub wall: std::time::Duration,
    /// Wall time spent stepping.
    pub stepping: std::time::Duration,
    /// The `.pvd` (written by rank 0).
    pub pvd: std::path::PathBuf,
}

/// Runs `scene` over the ranks of `comm` and writes its frames into `out`
/// (see the module). Every rank calls it; every rank returns the same
/// error when one fails ([`Error::Rank`], naming the lowest that did).
pub fn run_ranked<C: Comm>(
    scene: &Scene,
    out: &Path,
    comm: C,
    settings: RankedSettings,
) -> Result<RankedSummary> {
    let started = Instant::now();
    let mut comm = comm;
    let prepared = match comm.rank() {
        0 => std::fs::create_dir_all(out)
            .map_err(|error| Error::OutputFolder {
                path: out.to_path_buf(),
                error,
            })
            .and_then(|()| prepare_folder(out, &scene.name, settings.force)),
        _ => Ok(()),
    };
    agree(&mut comm, prepared)?;
    let sim = Simulation::new(scene);
    let mut series = Series::new(out, &format!("{}.pvd", scene.name));
    let written = match comm.rank() {
        0 => write_solids(scene, out, &mut series),
        _ => Ok(()),
    };
    agree(&mut comm, written)?;
    let part = Part::of(sim, scene, comm, settings.curve);
    drive(part, scene, out, &settings, series, 0, started)
}

/// Continues over the ranks of `comm` the run in `out` from its newest
/// valid checkpoint (written by a run of any number of processes), as
/// [`crate::run::resume`] does for one process: with the settings it
/// recorded, extended to `frames` when given; the checkpoint must belong
/// to `scene` when one is given. The frames are those of the
/// uninterrupted run, bit for bit.
pub fn resume_ranked<C: Comm>(
    out: &Path,
    scene: Option<&Scene>,
    frames: Option<u32>,
    comm: C,
    settings: RankedSettings,
) -> Result<RankedSummary> {
    let started = Instant::now();
    let mut comm = comm;
    let chosen = newest_checkpoint(out, scene).and_then(|(c, _)| {
        let mut header = c.header;
        if let Some(frames) = frames {
            extend(&mut header.scene, frames, out)?;
        }
        Ok((header, c.state))
    });
    let (header, state) = agree_on(&mut comm, chosen)?;
    let (scene, frame) = (&header.scene, header.frame);
    let restored = match comm.rank() {
        0 => remove_temporaries(out)
            .and_then(|()| restored_series(out, scene, frame))
            .and_then(|mut series| write_solids(scene, out, &mut series).map(|()| series)),
        _ => Ok(Series::new(out, &format!("{}.pvd", scene.name))),
    };
    let series = agree_on(&mut comm, restored)?;
    let sim = Simulation::restore(scene, state);
    let part = Part::of(sim, scene, comm, settings.curve);
    let settings = RankedSettings {
        checkpoint_every: header.checkpoint_every,
        force: true,
        ..settings
    };
    drive(part, scene, out, &settings, series, frame + 1, started)
}

/// One rank's part of a simulation: the simulation holding the particles
/// of its territory, and its [`Rank`].
struct Part<C: Comm> {
    sim: Simulation,
    rank: Rank<C>,
}

impl<C: Comm> Part<C> {
    /// Rank `comm.rank()`'s part of `sim` (which holds every particle):
    /// the territories are planned from it and the rest dropped.
    fn of(mut sim: Simulation, scene: &Scene, comm: C, curve: Curve) -> Self {
        let territory = Territory::plan(scene, &sim, curve, comm.size());
        let me = comm.rank();
        let keep: Vec<bool> = sim
            .particles()
            .position
            .iter()
            .map(|&x| territory.owner(x) == me)
            .collect();
        sim.particles_mut().retain(&keep);
        Part {
            sim,
            rank: Rank::new(comm, territory),
        }
    }
}

/// Writes frames `first..scene.frames` of `part` (which is at frame
/// `first`, or at `first - 1` when resuming), with checkpoints.
fn drive<C: Comm>(
    part: Part<C>,
    scene: &Scene,
    out: &Path,
    settings: &RankedSettings,
    mut series: Series,
    first: u32,
    started: Instant,
) -> Result<RankedSummary> {
    let Part { mut sim, mut rank } = part;
    let me = rank.rank();
    let mut stepping = std::time::Duration::ZERO;
    let mut searches = sim.searches();
    for frame in first..scene.frames {
        if frame > 0 {
            let t = Instant::now();
            advance_to_frame_with(&mut sim, scene, frame, &mut rank);
            stepping += t.elapsed();
        }
        sim.refresh_density_with(&mut rank);
        if frame == first {
            // The searches of planning and of the first frame are not the run's.
            searches = sim.searches();
        }
        agree(rank.comm(), sim.check_physical())?;
        let written = write_piece(&sim, &rank, scene, out, frame);
        agree(rank.comm(), written)?;
        let listed = match me {
            0 => list_frame(&sim, scene, out, frame, rank.comm().size(), &mut series),
            _ => Ok(()),
        };
        agree(rank.comm(), listed)?;
        let every = settings.checkpoint_every;
        if every > 0 && (frame % every == 0 || frame + 1 == scene.frames) {
            let written = checkpoint(&sim, &mut rank, scene, out, settings, frame);
            agree(rank.comm(), written)?;
        }
    }
    let owned = sim.particles().len() - rank.copy_count();
    let particles = rank.comm().sum(owned as u64);
    let sent = rank.traffic().particle_bytes();
    let particle_bytes = rank.comm().sum(sent);
    let most_particle_bytes = rank.comm().max(&[sent as f64])[0] as u64;
    Ok(RankedSummary {
        ranks: rank.comm().size(),
        particles,
        owned,
        copies: rank.copy_count(),
        steps: sim.steps(),
        searches: sim.searches() - searches,
        frames: scene.frames,
        removed: sim.removed(),
        emitted: sim.emitted(),
        traffic: rank.traffic(),
        particle_bytes,
        most_particle_bytes,
        wall: started.elapsed(),
        stepping,
        pvd: series.path(),
    })
}

/// Writes the checkpoint of frame `frame`: each rank its own particles
/// with the clock (`NAME_checkpoint_FFFF_rR.bin`), then, once every piece
/// is written, rank 0 the manifest naming them with their checksums and
/// particle counts. A crash before the manifest leaves the previous
/// checkpoint the newest. Any number of processes (one included) resumes
/// from it: the pieces are read in rank order, and the next search puts
/// the particles in cell order, by id within a cell, whatever order they
/// came in.
fn checkpoint<C: Comm>(
    sim: &Simulation,
    rank: &mut Rank<C>,
    scene: &Scene,
    out: &Path,
    settings: &RankedSettings,
    frame: u32,
) -> Result<()> {
    let p = sim.particles();
    let mine: Vec<bool> = p.id.iter().map(|&id| !rank.is_copy(id)).collect();
    let mut particles = p.clone();
    particles.retain(&mine);
    let count = particles.len() as u64;
    let file = checkpoint::piece_file_name(&scene.name, frame, rank.rank());
    let options = OutputOptions::default();
    let written = checkpoint::write(
        &out.join(&file),
        scene,
        options,
        settings.checkpoint_every,
        frame,
        &particles,
        sim.clock(),
    );
    let crc = agree_on(rank.comm(), written)?;
    let mut record = count.to_le_bytes().to_vec();
    record.extend_from_slice(&crc.to_le_bytes());
    let records = rank.comm().share(record);
    if rank.rank() != 0 {
        return Ok(());
    }
    let pieces = records
        .iter()
        .enumerate()
        .map(|(r, b)| Piece {
            file: checkpoint::piece_file_name(&scene.name, frame, r),
            particles: u64::get(b),
            crc32: u32::get(&b[8..]),
        })
        .collect();
    let manifest = out.join(checkpoint::manifest_file_name(&scene.name, frame));
    Manifest::new(frame, pieces).write(&manifest)?;
    prune_checkpoints(out, &scene.name)
}

/// Makes every rank return the same error when `result` is one on any:
/// [`Error::Rank`] naming the lowest failing rank and its error.
fn agree<C: Comm>(comm: &mut C, result: Result<()>) -> Result<()> {
    agree_on(comm, result)
}

/// [`agree`] for a result that carries a value on success.
fn agree_on<C: Comm, T>(comm: &mut C, result: Result<T>) -> Result<T> {
    let message = match &result {
        Ok(_) => Vec::new(),
        Err(e) => format!("{e}").into_bytes(),
    };
    let messages = comm.share(message);
    match messages.iter().enumerate().find(|(_, m)| !m.is_empty()) {
        None => result,
        Some((rank, message)) => Err(Error::Rank {
            rank,
            ranks: comm.size(),
            message: String::from_utf8_lossy(message).into_owned(),
        }),
    }
}

/// Writes this rank's piece of frame `frame`: the particles it owns.
fn write_piece<C: Comm>(
    sim: &Simulation,
    rank: &Rank<C>,
    scene: &Scene,
    out: &Path,
    frame: u32,
) -> Result<()> {
    let p = sim.particles();
    let owned: Vec<usize> = (0..p.len()).filter(|&i| !rank.is_copy(p.id[i])).collect();
    let pressures = sim.pressures();
    let positions: Vec<_> = owned.iter().map(|&i| p.position[i]).collect();
    let velocities: Vec<_> = owned.iter().map(|&i| p.velocity[i]).collect();
    let densities: Vec<_> = owned.iter().map(|&i| p.density[i]).collect();
    let pressures: Vec<_> = owned.iter().map(|&i| pressures[i]).collect();
    let ids: Vec<_> = owned.iter().map(|&i| p.id[i]).collect();
    let mut fields = frame_fields(sim, scene);
    fields.push(("rank", rank.rank() as f64));
    let file = piece_file_name(&scene.name, frame, rank.rank());
    write_vtu(
        &out.join(file),
        &Frame {
            time: sim.time(),
            positions: &positions,
            velocities: &velocities,
            densities: &densities,
            pressures: &pressures,
            ids: &ids,
            field_data: &fields,
        },
        &scene.output,
    )
}

/// Rank 0: writes the `.pvtu` of frame `frame` and lists it in `series`.
fn list_frame(
    sim: &Simulation,
    scene: &Scene,
    out: &Path,
    frame: u32,
    ranks: usize,
    series: &mut Series,
) -> Result<()> {
    let parts = write_moving_solids(scene, out, frame, sim.time())?;
    let pieces: Vec<String> = (0..ranks)
        .map(|r| piece_file_name(&scene.name, frame, r))
        .collect();
    let file = parallel_frame_file_name(&scene.name, frame);
    write_pvtu(&out.join(&file), &pieces, &scene.output)?;
    series.push_with(sim.time(), &file, parts)
}
