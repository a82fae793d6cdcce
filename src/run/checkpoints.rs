//! Consumes a run's simulation and settings and produces its checkpoints:
//! one file of one process, or a piece per rank and a manifest; and reads
//! the newest valid one back to resume, with the run's collections as they
//! stood at its frame.

use std::path::Path;

use super::files::{
    frame_file_name, hash_stats_file_name, moving_solids_file_name, parallel_frame_file_name,
    probes_file_name, remove_temporaries,
};
use super::{Output, RunSettings, output};
use crate::error::{Error, Result};
use crate::hash::stats::Stats;
use crate::io::OutputOptions;
use crate::io::checkpoint::{
    self, CheckpointError,
    manifest::{Manifest, Piece},
};
use crate::io::series::Series;
use crate::io::vtk::read_frame;
use crate::io::wire::Wire;
use crate::peers::{Peers, Ranks};
use crate::probes::Log;
use crate::scene::Scene;
use crate::sim::Simulation;
use crate::surface::folder::SurfaceSeries;

/// The newest valid checkpoint in `out` (of `scene`, when given), and the
/// reasons the newer ones were passed over; with none valid, the error of
/// the newest.
pub(crate) fn newest_checkpoint(
    out: &Path,
    scene: Option<&Scene>,
) -> Result<(checkpoint::Checkpoint, Vec<Error>)> {
    let mut skipped = Vec::new();
    for (_, path) in &checkpoint::list_any(out)? {
        match checkpoint::read(path) {
            Ok(c) => match scene {
                Some(s) if !same_run(s, &c.header.scene) => {
                    skipped.push(Error::Checkpoint(CheckpointError::OtherScene {
                        path: path.clone(),
                        found: c.header.scene.name,
                        found_origin: c.header.scene.origin,
                        given: s.name.clone(),
                        given_origin: s.origin.clone(),
                    }))
                }
                _ => return Ok((c, skipped)),
            },
            Err(e) => skipped.push(e),
        }
    }
    Err(skipped.into_iter().next().unwrap_or_else(|| {
        Error::Checkpoint(CheckpointError::Missing {
            path: out.to_path_buf(),
            purpose: "resume from",
        })
    }))
}

/// Whether `given` is the scene a checkpoint recorded, but for its frame count (which
/// `--frames` may extend).
fn same_run(given: &Scene, recorded: &Scene) -> bool {
    let mut given = given.clone();
    given.frames = recorded.frames;
    given == *recorded
}

/// Sets the frame count of a run being resumed to `frames`, which may not be fewer than it had.
pub(crate) fn extend(scene: &mut Scene, frames: u32, out: &Path) -> Result<()> {
    if frames < scene.frames {
        return Err(Error::Checkpoint(CheckpointError::Shorter {
            path: out.to_path_buf(),
            frames: scene.frames,
            asked: frames,
        }));
    }
    scene.frames = frames;
    Ok(())
}

/// Writes the checkpoint after `frame` and removes all but the newest two:
/// one file of every particle alone, else a piece per rank and a
/// manifest ([`write_pieces`]).
pub(crate) fn write(
    sim: &Simulation,
    peers: &mut impl Peers,
    (scene, out, settings): (&Scene, &Path, &RunSettings),
    frame: u32,
) -> Result<()> {
    if peers.size() > 1 {
        return write_pieces(sim, peers, (scene, out, settings), frame);
    }
    let path = out.join(checkpoint::file_name(&scene.name, frame));
    checkpoint::write(
        &path,
        scene,
        settings.options,
        settings.checkpoint_every,
        frame,
        sim.particles(),
        sim.clock(),
    )?;
    prune_checkpoints(out, &scene.name)
}

/// Writes the checkpoint of frame `frame` of a distributed run: each rank
/// its own particles with the clock (`NAME_checkpoint_FFFF_rR.bin`), then,
/// once every piece is written, rank 0 the manifest naming them with their
/// checksums and particle counts. A crash before the manifest leaves the
/// previous checkpoint the newest. Any number of processes (one included)
/// resumes from it: the pieces are read in rank order, and the next search
/// puts the particles in cell order, by id within a cell, whatever order
/// they came in.
fn write_pieces(
    sim: &Simulation,
    peers: &mut impl Peers,
    (scene, out, settings): (&Scene, &Path, &RunSettings),
    frame: u32,
) -> Result<()> {
    let p = sim.particles();
    let mine: Vec<bool> = p.id.iter().map(|&id| !peers.is_copy(id)).collect();
    let mut particles = p.clone();
    particles.retain(&mine);
    let count = particles.len() as u64;
    let file = checkpoint::piece_file_name(&scene.name, frame, peers.rank());
    let written = checkpoint::write(
        &out.join(&file),
        scene,
        settings.options,
        settings.checkpoint_every,
        frame,
        &particles,
        sim.clock(),
    );
    let crc = agree_on(peers, written)?;
    let mut record = count.to_le_bytes().to_vec();
    record.extend_from_slice(&crc.to_le_bytes());
    let records = peers.share(record);
    if peers.rank() != 0 {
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

/// Makes every process return the same error when `result` is one on any:
/// alone, the error itself; among several, [`Error::Rank`] naming the
/// lowest failing rank and its error.
pub(crate) fn agree(peers: &mut impl Ranks, result: Result<()>) -> Result<()> {
    agree_on(peers, result)
}

/// [`agree`] for a result that carries a value on success.
pub(crate) fn agree_on<T>(peers: &mut impl Ranks, result: Result<T>) -> Result<T> {
    if peers.size() == 1 {
        return result;
    }
    let message = match &result {
        Ok(_) => Vec::new(),
        Err(e) => format!("{e}").into_bytes(),
    };
    let messages = peers.share(message);
    match messages.iter().enumerate().find(|(_, m)| !m.is_empty()) {
        None => result,
        Some((rank, message)) => Err(Error::Rank {
            rank,
            ranks: peers.size(),
            message: String::from_utf8_lossy(message).into_owned(),
        }),
    }
}

/// Removes all but the two newest checkpoints of scene `name` in `out`
/// (files or manifests with their pieces), and the pieces no remaining
/// manifest names: a crash between the newest and the one before it
/// still leaves one to resume from.
pub(crate) fn prune_checkpoints(out: &Path, name: &str) -> Result<()> {
    let all = checkpoint::list(out, name)?;
    for (_, old) in all.iter().skip(2) {
        checkpoint::remove(old)?;
    }
    let kept: Vec<u32> = all.iter().take(2).map(|(f, _)| *f).collect();
    for piece in checkpoint::orphan_pieces(out, name, &kept)? {
        std::fs::remove_file(&piece).map_err(|e| Error::io(&piece, e))?;
    }
    Ok(())
}

/// The `.pvd` of frames `0..=frame` of a run being resumed: the entries of
/// the existing collection up to that frame, or, when it is missing or
/// disagrees, one entry per frame file read back.
pub(crate) fn restored_series(out: &Path, scene: &Scene, frame: u32) -> Result<Series> {
    let pvd = format!("{}.pvd", scene.name);
    // Frame f is `NAME_FFFF.vtu`, or `NAME_FFFF.pvtu` when a distributed
    // run wrote it.
    let of_frame = |f: u32, file: &str| {
        file == frame_file_name(&scene.name, f) || file == parallel_frame_file_name(&scene.name, f)
    };
    if let Ok(existing) = Series::read(&out.join(&pvd)) {
        let kept: Vec<(f64, String)> = existing
            .entries()
            .iter()
            .filter(|(_, file)| (0..=frame).any(|f| of_frame(f, file)))
            .cloned()
            .collect();
        if kept.len() == frame as usize + 1
            && kept.iter().zip(0..).all(|((_, file), f)| of_frame(f, file))
        {
            return Ok(Series::with_entries(out, &pvd, kept));
        }
    }
    let mut entries = Vec::new();
    for f in 0..=frame {
        let parallel = parallel_frame_file_name(&scene.name, f);
        let name = match out.join(&parallel).exists() {
            true => parallel,
            false => frame_file_name(&scene.name, f),
        };
        let frame = read_frame(&out.join(&name))?;
        entries.push((frame.time, name));
    }
    Ok(Series::with_entries(out, &pvd, entries))
}

/// The hash statistics CSV of frames `0..=frame`, from the existing file.
pub(crate) fn restored_hash_csv(out: &Path, name: &str, frame: u32) -> String {
    let mut csv = format!("frame,time,{}\n", Stats::CSV_HEADER);
    if let Ok(text) = std::fs::read_to_string(out.join(hash_stats_file_name(name))) {
        for line in text.lines().skip(1) {
            let f = line.split(',').next().and_then(|f| f.parse::<u32>().ok());
            if f.is_some_and(|f| f <= frame) {
                csv.push_str(line);
                csv.push('\n');
            }
        }
    }
    csv
}

/// The run's collections as they stood at frame `frame` (at time `time`):
/// its `.pvd` (with the moving solids' files beside each frame), the static
/// solids written again, its hash statistics and surfaces as the `options`
/// ask, its probes file cut after `time` with the moving averages rebuilt
/// from the rows kept; the temporaries of an interrupted write removed.
pub(crate) fn restored_output(
    out: &Path,
    scene: &Scene,
    (frame, time): (u32, f64),
    options: OutputOptions,
) -> Result<Output> {
    let mut series = restored_series(out, scene, frame)?;
    if scene.solids.iter().any(|s| !s.motion.is_static()) {
        for k in 0..series.entries().len() {
            series.set_parts(k, vec![moving_solids_file_name(&scene.name, k as u32)]);
        }
    }
    output::write_solids(scene, out, &mut series)?;
    remove_temporaries(out)?;
    let probes = match scene.probes.is_empty() {
        true => None,
        false => Some(Log::resume(
            &out.join(probes_file_name(&scene.name)),
            &scene.probes,
            time,
        )?),
    };
    Ok(Output {
        probes,
        series,
        hash_csv: options
            .hash_stats
            .then(|| restored_hash_csv(out, &scene.name, frame)),
        surfaces: options
            .surface
            .then(|| SurfaceSeries::restore(out, &scene.name, |f, _| f <= frame)),
        skipped: Vec::new(),
    })
}
