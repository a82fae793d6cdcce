//! sparsph: a smoothed particle hydrodynamics simulator of sparse
//! free-surface scenes, built around a spatial hash that stores only the
//! occupied cells.
//!
//! The modules are the pipeline stages in data-flow order: a [`scene`] is
//! validated and filled with [`particles`] (its bodies and [`solids`]
//! shaped by [`geometry`], its inflows and sinks in [`sources`]); each step
//! the [`hash`] sorts them by the Morton key of their cell and tables the
//! occupied cells; [`neighbors`] lists each particle's neighbours; the
//! model in [`physics`] sums densities and forces over them with a
//! [`kernel`], the [`boundary`] and [`tension`] terms included;
//! [`integrate`] advances the leapfrog and applies the walls; [`sim`] runs
//! those stages in order. [`io`] writes VTK frames and checkpoints, [`run`]
//! drives a whole run (one frame loop for one process and for ranks) for
//! the [`cli`], and [`surface`] reconstructs the fluid's free surface of
//! its frames; [`distributed`] partitions a scene's cells among processes
//! and runs a simulation over several of them, each stepping its part with
//! the [`peers`] it trades with. [`probes`] reads a run's pressure probes
//! and height gauges into its `NAME_probes.csv`; [`measure`] compares runs
//! with experiment, [`bench`] times them; [`error`] is the library's one error type, [`os`]
//! the machine's memory, [`random`] the seeded generator of the benchmarks,
//! tools and tests.

pub mod bench;
pub mod boundary;
pub mod cli;
pub mod distributed;
pub mod error;
pub mod geometry;
pub mod hash;
pub mod integrate;
pub mod io;
pub mod kernel;
pub mod measure;
pub mod neighbors;
pub mod os;
pub mod particles;
pub mod peers;
pub mod physics;
pub mod probes;
pub mod random;
pub mod run;
pub mod scene;
pub mod sim;
pub mod solids;
pub mod sources;
pub mod surface;
pub mod tension;

pub use error::{Error, Result, SceneError};
pub use particles::Particles;
pub use scene::Scene;
pub use sim::Simulation;
