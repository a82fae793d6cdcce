//! Consumes a scene's name and an output folder and produces the names of
//! every file a run writes there (frames, pieces, solids, statistics,
//! probes), and
//! the folder made ready: files of an earlier run of the same name removed,
//! foreign files refused, temporaries of an interrupted write cleared.

use std::path::Path;

use crate::error::{Error, Result};

/// The file name of the hash statistics of a scene called `name`.
pub fn hash_stats_file_name(name: &str) -> String {
    format!("{name}_hash.csv")
}

/// The file name of the probes' and gauges' readings of a scene called
/// `name` (`crate::probes::csv`).
pub fn probes_file_name(name: &str) -> String {
    format!("{name}_probes.csv")
}

/// The file name of frame `frame` of a scene called `name`.
pub fn frame_file_name(name: &str, frame: u32) -> String {
    format!("{name}_{frame:04}.vtu")
}

/// The file name of rank `rank`'s piece of frame `frame` of a distributed
/// run of a scene called `name`.
pub fn piece_file_name(name: &str, frame: u32, rank: usize) -> String {
    format!("{name}_{frame:04}_r{rank}.vtu")
}

/// The file name of the parallel file (`.pvtu`) listing the pieces of
/// frame `frame` of a distributed run of a scene called `name`.
pub fn parallel_frame_file_name(name: &str, frame: u32) -> String {
    format!("{name}_{frame:04}.pvtu")
}

/// The file the solids of scene `name` are written to.
pub fn solids_file_name(name: &str) -> String {
    format!("{name}_solids.vtu")
}

/// The file the moving solids of scene `name` are written to at `frame`.
pub fn moving_solids_file_name(name: &str, frame: u32) -> String {
    format!("{name}_solids_{frame:04}.vtu")
}

/// True for the files a run of scene `name` writes.
fn written_by_sparsph(file: &str, name: &str) -> bool {
    let file = file
        .strip_prefix('.')
        .and_then(|f| f.strip_suffix(".tmp"))
        .unwrap_or(file);
    let digits = |s: &str, suffix: &str| {
        s.strip_suffix(suffix)
            .is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()))
    };
    // `FFFF_rR` and the suffix: a rank's piece of frame FFFF.
    let ranked = |s: &str, suffix: &str| {
        s.split_once("_r").is_some_and(|(f, r)| {
            !f.is_empty() && f.bytes().all(|b| b.is_ascii_digit()) && digits(r, suffix)
        })
    };
    let Some(rest) = file.strip_prefix(name) else {
        return false;
    };
    rest == ".pvd"
        || rest == "_surface.pvd"
        || rest == "_hash.csv"
        || rest == "_probes.csv"
        || rest == "_solids.vtu"
        || rest
            .strip_prefix("_solids_")
            .is_some_and(|r| digits(r, ".vtu"))
        || rest.strip_prefix('_').is_some_and(|r| digits(r, ".vtu"))
        || rest.strip_prefix('_').is_some_and(|r| digits(r, ".pvtu"))
        || rest.strip_prefix('_').is_some_and(|r| ranked(r, ".vtu"))
        || rest
            .strip_prefix("_surface_")
            .is_some_and(|r| digits(r, ".vtu"))
        || rest
            .strip_prefix("_checkpoint_")
            .is_some_and(|r| digits(r, ".bin") || digits(r, ".json") || ranked(r, ".bin"))
}

/// Checks that `out` holds only files a run of `name` writes (unless
/// `force`), then removes every file of an earlier run of `name` there
/// (frames, series, solids, surfaces, hash statistics, checkpoints,
/// temporaries), so that no stale frame outlives the new run and a later
/// `--resume` cannot pick up a stale checkpoint. With `force`, files of
/// other names stay.
pub(crate) fn prepare_folder(out: &Path, name: &str, force: bool) -> Result<()> {
    let mut foreign = Vec::new();
    let mut ours = Vec::new();
    for entry in std::fs::read_dir(out).map_err(|e| Error::io(out, e))? {
        let entry = entry.map_err(|e| Error::io(out, e))?;
        let file = entry.file_name().to_string_lossy().into_owned();
        match written_by_sparsph(&file, name) && entry.path().is_file() {
            true => ours.push(entry.path()),
            false => foreign.push(file),
        }
    }
    if !foreign.is_empty() && !force {
        foreign.sort();
        foreign.truncate(5);
        return Err(Error::ForeignFiles {
            path: out.to_path_buf(),
            files: foreign,
        });
    }
    for old in ours {
        std::fs::remove_file(&old).map_err(|e| Error::io(&old, e))?;
    }
    Ok(())
}

/// Removes the temporary files (`.NAME.tmp`) that an interrupted write
/// left; they never replaced a complete file.
pub(crate) fn remove_temporaries(out: &Path) -> Result<()> {
    for entry in std::fs::read_dir(out).map_err(|e| Error::io(out, e))? {
        let entry = entry.map_err(|e| Error::io(out, e))?;
        let file = entry.file_name().to_string_lossy().into_owned();
        if file.starts_with('.') && file.ends_with(".tmp") && entry.path().is_file() {
            std::fs::remove_file(entry.path()).map_err(|e| Error::io(entry.path(), e))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_probes_file_counts_as_a_file_sparsph_writes() {
        assert!(written_by_sparsph("run_probes.csv", "run"));
        assert!(written_by_sparsph(".run_probes.csv.tmp", "run"));
        assert!(!written_by_sparsph("run_probes2.csv", "run"));
        assert!(!written_by_sparsph("other_probes.csv", "run"));
    }

    #[test]
    fn surfaces_count_as_files_sparsph_writes() {
        for file in [
            "run_surface.pvd",
            "run_surface_0012.vtu",
            ".run_surface_0003.vtu.tmp",
        ] {
            assert!(written_by_sparsph(file, "run"), "{file}");
        }
        for file in ["run_surface_.vtu", "run_surface_x.vtu", "other_surface.pvd"] {
            assert!(!written_by_sparsph(file, "run"), "{file}");
        }
    }

    #[test]
    fn a_distributed_runs_pieces_and_parallel_files_count_as_files_sparsph_writes() {
        for file in [
            "run_0003_r0.vtu",
            "run_0003_r17.vtu",
            "run_0003.pvtu",
            "run_checkpoint_0004_r3.bin",
            "run_checkpoint_0004.json",
        ] {
            assert!(written_by_sparsph(file, "run"), "{file}");
        }
        for file in [
            "run_0003_r.vtu",
            "run__r1.vtu",
            "run_0003_rx.vtu",
            "run_x.pvtu",
            "run_checkpoint_0004_r.bin",
            "run_checkpoint_.json",
        ] {
            assert!(!written_by_sparsph(file, "run"), "{file}");
        }
    }
}
