//! Consumes failures from every stage at the library boundary and produces one
//! typed [`Error`] whose `Display` names the file, the key and the rule: the
//! scene's [`SceneError`], the frames' [`VtkError`], the
//! checkpoints' [`CheckpointError`], the surfaces'
//! [`SurfaceError`] and the memory check's
//! [`MemoryError`] come in by `From`.

mod checkpoint;
mod memory;
mod surface;
mod vtk;

use std::path::PathBuf;

use glam::DVec3;

pub use checkpoint::CheckpointError;
pub use memory::MemoryError;
pub use surface::SurfaceError;
pub use vtk::VtkError;

/// Every way a library call can fail, a variant per stage (each stage's
/// own error type where it has one). The CLI prints it as `sparsph:
/// {err:#}` and exits with code 2.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A scene file (or a `--set` override) broke a rule; nothing was written.
    #[error(transparent)]
    Scene(#[from] SceneError),

    /// Reading or writing a file failed. The cause is part of the message
    /// (not a separate `source`), so `{:#}` does not print it twice.
    #[error("{}: {error}", path.display())]
    Io {
        /// The file or folder that could not be read or written.
        path: PathBuf,
        /// What the operating system said.
        error: std::io::Error,
    },

    /// The output folder could not be created.
    #[error("cannot create the output folder {}: {error}", path.display())]
    OutputFolder {
        /// The folder.
        path: PathBuf,
        /// What the operating system said.
        error: std::io::Error,
    },

    /// A VTK file could not be encoded or decoded.
    #[error(transparent)]
    Vtk(#[from] VtkError),

    /// A checkpoint could not be written or is unusable.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),

    /// A run folder's surfaces could not be reconstructed.
    #[error(transparent)]
    Surface(#[from] SurfaceError),

    /// The scene's run would need more memory than the machine has.
    #[error(transparent)]
    Memory(#[from] MemoryError),

    /// The output folder holds files that sparsph did not write.
    #[error(
        "the output folder {} holds files sparsph did not write ({}); choose another `--out` \
         or pass `--force` to write beside them",
        path.display(),
        files.join(", ")
    )]
    ForeignFiles {
        /// The output folder.
        path: PathBuf,
        /// Some of the files, by name.
        files: Vec<String>,
    },

    /// The state became non-finite: the run stopped after the last good frame.
    #[error(
        "the simulation blew up at step {step} (t = {time} s): particle {id} has {quantity} = \
         {value}; the frames before were kept. The time step is likely too large for the speed \
         of sound: try `dt = \"auto\"` or a smaller `dt`"
    )]
    BlowUp {
        /// The step after which the check failed.
        step: u64,
        /// Simulated time (s).
        time: f64,
        /// Stable id of the first offending particle.
        id: u32,
        /// Which field went wrong: `position`, `velocity` or `density`.
        quantity: &'static str,
        /// The offending value, printed.
        value: String,
    },

    /// The state left the range the model is valid in (a density far above
    /// `rho0`, or a speed beyond the speed of sound): the run stopped after
    /// the last good frame instead of writing a meaningless one.
    #[error(
        "the simulation left the physical range at step {step} (t = {time} s): particle {id} has \
         {quantity} = {value}, beyond {limit}; the frames before were kept. {hint}"
    )]
    Unphysical {
        /// The step after which the check failed.
        step: u64,
        /// Simulated time (s).
        time: f64,
        /// Stable id of the first offending particle.
        id: u32,
        /// `density` or `speed`.
        quantity: &'static str,
        /// The offending value, with its unit.
        value: String,
        /// The bound it broke, in words.
        limit: String,
        /// What to change.
        hint: &'static str,
    },

    /// A rank of a distributed run failed; every rank stops with this
    /// error, which names the first rank that failed and why.
    #[error("rank {rank} of {ranks} stopped the distributed run: {message}")]
    Rank {
        /// The lowest rank that failed.
        rank: usize,
        /// Ranks in the run.
        ranks: usize,
        /// Its error, printed.
        message: String,
    },

    /// A run's probes file (`NAME_probes.csv`) cannot be continued: a
    /// resume needs its rows up to the checkpoint, which rebuild the
    /// moving averages.
    #[error("{}{}: {message}", path.display(), line.map(|l| format!(":{l}")).unwrap_or_default())]
    ProbesFile {
        /// The file.
        path: PathBuf,
        /// The offending line (1-based), where there is one.
        line: Option<usize>,
        /// What is wrong, and what to do.
        message: String,
    },

    /// The call needs a capability this build of sparsph leaves out.
    #[error("this sparsph was built without {what}; build it with {how}")]
    NotBuilt {
        /// The capability, in words.
        what: &'static str,
        /// The build that has it.
        how: &'static str,
    },
}

/// A scene that breaks a rule, with where it was read from.
#[derive(Debug, thiserror::Error)]
#[error("{origin}{}: {message}", location.map(|(l, c)| format!(":{l}:{c}")).unwrap_or_default())]
pub struct SceneError {
    /// The file name, or `built-in scene` / `--set` for other sources.
    pub origin: String,
    /// Line and column (1-based) of the offending key, where known.
    pub location: Option<(usize, usize)>,
    /// The rule, naming the key and the value: "`h` must be > 0, got -0.05".
    pub message: String,
}

impl Error {
    /// Wraps an I/O error with the path it concerns.
    pub fn io(path: impl Into<PathBuf>, error: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            error,
        }
    }
}

/// Shorthand for results of the library.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// A number as error messages show it: plain when moderate, in exponent
/// form when huge or tiny (`f64`'s `Display` spells `1e308` out in 309
/// digits).
pub struct Num(pub f64);

impl std::fmt::Display for Num {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let x = self.0;
        if x.is_finite() && x != 0.0 && !(1e-6..1e9).contains(&x.abs()) {
            write!(f, "{x:e}")
        } else {
            write!(f, "{x}")
        }
    }
}

/// A vector as error messages show it: `[x, y, z]`, each a [`Num`].
pub struct Vector(pub DVec3);

impl std::fmt::Display for Vector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "[{}, {}, {}]",
            Num(self.0.x),
            Num(self.0.y),
            Num(self.0.z)
        )
    }
}
