//! Consumes failures from every stage at the library boundary and produces one
//! typed [`Error`] whose `Display` names the file, the key and the rule.

use std::path::PathBuf;

/// Every way a library call can fail. The CLI prints it as `sparsph: {err:#}`
/// and exits with code 2.
#[derive(Debug, thiserror::Error)]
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
    #[error("{}: {message}", path.display())]
    Vtk {
        /// The VTK file concerned.
        path: PathBuf,
        /// What went wrong, in words.
        message: String,
    },

    /// A checkpoint could not be written or is unusable.
    #[error("checkpoint {}: {message}", path.display())]
    Checkpoint {
        /// The checkpoint file.
        path: PathBuf,
        /// What is wrong with it, in words.
        message: String,
    },

    /// A run folder's surfaces could not be reconstructed: the folder holds
    /// no run, a frame lacks the lengths the reconstruction needs, or
    /// splashsurf refused the particles.
    #[error("{}: {message}", path.display())]
    Surface {
        /// The folder, frame or `.pvd` concerned.
        path: PathBuf,
        /// What is wrong, in words.
        message: String,
    },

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

    /// A request the library cannot honour as asked: settings out of range, or a capability
    /// this build leaves out.
    #[error("{0}")]
    Usage(String),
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
