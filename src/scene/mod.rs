//! Consumes a scene (a TOML file, a built-in name, `--set` overrides) and
//! produces a validated [`Scene`] with its derived quantities, and from it
//! the initial particles.
//!
//! Loading has two stages: the text is deserialized into a serde mirror
//! (`file.rs`, unknown keys refused), then every rule is checked once while
//! the mirror is turned into a [`Scene`]. Errors name the file, line, column
//! and key.

mod file;
mod fill;
mod model;
mod output;
mod overrides;
mod probes;
mod solids;
mod sources;
mod tension;
mod validate;

use std::path::Path;

use glam::DVec3;
use serde::Deserialize;

use crate::error::SceneError;
pub use crate::error::{Num, Vector};
use crate::geometry::{Domain, Shape};
pub use crate::hash::CellSize;
use crate::hash::table::TableConfig;
use crate::hash::{CellGeometry, KeyWidth};
use crate::solids::Solid;
use crate::sources::{Emitter, Sink};
use file::{S, SceneFile, ShapeName};
pub use fill::{InitialState, MAX_PARTICLES, particle_estimate};
pub use model::{CourseParams, DEFAULT_DENSITY_DIFFUSION, DensityForm, Model, WcsphParams};
pub use output::{Compression, Encoding, Output, PointArray};
pub use probes::{FILTERED_SUFFIX, Gauge, Probe, Probes};
pub use tension::{Tension, TensionModel};
use validate::Validator;

/// The scene that `sparsph run` runs when given none: the course dam break.
pub const DAM_BREAK: &str = include_str!("../../scenes/dam_break.toml");
/// The course's second scene: a sphere of water in the middle of the box.
pub const DROP: &str = include_str!("../../scenes/drop.toml");

/// Built-in scenes by name, with their text.
pub const BUILT_IN: [(&str, &str); 2] = [("dam_break", DAM_BREAK), ("drop", DROP)];

/// How the lattice that fills bodies is laid out.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Lattice {
    /// Coordinates accumulated in `f32` from the domain's minimum corner
    /// (`x += spacing`), as in the course code.
    Course,
    /// Coordinates `min + i * spacing` computed in `f64`.
    Exact,
    /// Coordinates `min + (i + 1/2) * spacing` in `f64`: every particle
    /// centred in its own lattice cube, half a spacing from the walls.
    Staggered,
}

/// A region of fluid in the initial state.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Body {
    /// Where the fluid is.
    pub shape: Shape,
    /// Initial velocity (m/s).
    pub velocity: DVec3,
}

/// How long a step is.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum TimeStep {
    /// The same step every time (s).
    Fixed(f64),
    /// The largest stable step for the current state:
    /// `dt = min(cfl * h / (c0 + v_max), cfl * sqrt(h / a_max))`, the
    /// Courant condition on the sound speed `c0` plus the fastest particle
    /// and the force condition of Monaghan (1992, ARA&A 30:543, sec. 10),
    /// clamped so that frames by interval fall at exact times.
    Auto {
        /// Safety factor of both conditions (default 0.25).
        cfl: f64,
    },
}

/// When output frames are written. Frame 0 is always the initial state.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Cadence {
    /// Every so many steps, with the course code's count: frame `k >= 1`
    /// comes after `1 + k * steps` steps (its leapfrog start step counts).
    Steps(u32),
    /// Every so many simulated seconds: frame `k` at exactly `k * interval`.
    Interval(f64),
}

/// A validated scene: every rule holds, derived quantities are computed.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Scene {
    /// Short name, used for the output files.
    pub name: String,
    /// One line about the scene.
    pub description: String,
    /// Where the scene came from (a file name or `built-in scene NAME`).
    pub origin: String,
    /// The physics model, with its own parameters.
    pub model: Model,
    /// Support radius `h` (m): particles interact when closer than it.
    pub support_radius: f64,
    /// The time step rule.
    pub time_step: TimeStep,
    /// Reference density `rho0` (kg/m^3).
    pub rest_density: f64,
    /// Particle mass (kg); `None` for the course's mass normalisation.
    pub mass: Option<f64>,
    /// Gravity (m/s^2).
    pub gravity: DVec3,
    /// Time over which gravity rises smoothly from zero to its full value
    /// (s); 0 applies it at once. See [`gravity_ramp_factor`].
    pub gravity_ramp: f64,
    /// Fraction of the speed a particle keeps at a reflecting wall.
    pub restitution: f64,
    /// Lattice spacing of the initial fill (m).
    pub spacing: f64,
    /// How the lattice coordinates are generated.
    pub lattice: Lattice,
    /// Cell side of the spatial hash, and so its stencil.
    pub cell_size: CellSize,
    /// Neighbour-list skin, a fraction of `h` in `[0, 1]` ([`DEFAULT_SKIN`]
    /// unless given): with `skin > 0` the lists hold the pairs closer than
    /// `h (1 + skin)` and are kept until some particle has moved
    /// `skin h / 2` since their search (and at every frame); 0 searches
    /// every step. A skin too thin for the flow is dropped until the next
    /// frame (`Simulation::step`).
    #[serde(default)]
    pub skin: f64,
    /// Output frames, frame 0 (the initial state) included.
    pub frames: u32,
    /// When frames are written.
    pub cadence: Cadence,
    /// The domain and its walls.
    pub domain: Domain,
    /// Hash function, probing and maximum load of the cell table.
    pub hash: TableConfig,
    /// Width of the cell keys (`hash.key`), chosen at load: 64 bits where
    /// the domain fits them, else 128.
    #[serde(default)]
    pub key: KeyWidth,
    /// The fluid bodies, in file order.
    pub bodies: Vec<Body>,
    /// The obstacles, in file order.
    #[serde(default)]
    pub solids: Vec<Solid>,
    /// The inflows, in file order.
    #[serde(default)]
    pub emitters: Vec<Emitter>,
    /// The regions that remove the fluid entering them, in file order.
    #[serde(default)]
    pub sinks: Vec<Sink>,
    /// What frames hold and how they are compressed.
    #[serde(default)]
    pub output: Output,
    /// The pressure probes and height gauges the run records in
    /// `NAME_probes.csv` (none: no such file). Left out of a checkpoint's
    /// scene when empty, so a scene without probes checkpoints as before.
    #[serde(default, skip_serializing_if = "Probes::is_empty")]
    pub probes: Probes,
}

/// The neighbour-list skin of a scene that gives none (see [`Scene::skin`]):
/// of 0, 0.05, 0.08, 0.1 and 0.2 the fastest on most scenes measured (the
/// course dam break from rest, `wcsph` Martin & Moyce; 0.1 was slightly
/// faster on the moving dam break and the hydrostatic column), and below
/// 0.088, where the course lattice's second shell (`sqrt 2` spacings =
/// `1.088 h`) would enter the lists and triple them (docs/performance.md).
pub const DEFAULT_SKIN: f64 = 0.08;

/// The largest number of lattice steps per axis the `course` lattice may
/// take: beyond it, `f32` accumulation drifts by a sizeable fraction of a
/// spacing.
pub const COURSE_LATTICE_MAX_STEPS: f64 = 65536.0;

impl Scene {
    /// Reads and validates the scene file at `path`, applying `overrides`
    /// (`KEY=VALUE`, see [`Scene::parse`]).
    pub fn from_file(path: &Path, overrides: &[String]) -> Result<Scene, SceneError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| SceneError {
            origin: origin.clone(),
            location: None,
            message: format!("cannot read the scene file: {e}"),
        })?;
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "scene".into());
        Scene::parse(&text, &origin, &stem, overrides)
    }

    /// A built-in scene by name (see [`BUILT_IN`]).
    pub fn built_in(name: &str, overrides: &[String]) -> Result<Scene, SceneError> {
        let Some((_, text)) = BUILT_IN.iter().find(|(n, _)| *n == name) else {
            return Err(SceneError {
                origin: "built-in scenes".into(),
                location: None,
                message: format!(
                    "no built-in scene `{name}`; there are: {}",
                    BUILT_IN.map(|(n, _)| n).join(", ")
                ),
            });
        };
        Scene::parse(text, &format!("built-in scene {name}"), name, overrides)
    }

    /// Parses and validates scene `text` read from `origin`. `default_name`
    /// names the scene when it has no `name` key. Each override is
    /// `KEY=VALUE`, where KEY is a dotted path (`h`, `domain.max`,
    /// `body.0.radius`) and VALUE a TOML value (a bare word is a string).
    pub fn parse(
        text: &str,
        origin: &str,
        default_name: &str,
        overrides: &[String],
    ) -> Result<Scene, SceneError> {
        let mut source = overrides::Source::new(origin, text);
        let table = toml::de::DeTable::parse(text).map_err(|e| source.toml_error(&e, None))?;
        let table = source.apply(table, overrides)?;
        let keys = table.get_ref().clone();
        let file = SceneFile::deserialize(toml::de::Deserializer::from(table))
            .map_err(|e| source.toml_error(&e, Some(&keys)))?;
        Validator { source: &source }.scene(file, default_name)
    }

    /// Fills the bodies with particles on the scene's lattice.
    pub fn initial_state(&self) -> InitialState {
        fill::fill(self).expect("a validated scene fills without error")
    }

    /// The cells of this scene's spatial hash, for the search radius
    /// `h (1 + skin)`, with the scene's key width.
    pub fn cell_geometry(&self) -> CellGeometry {
        self.cell_geometry_for(self.support_radius * (1.0 + self.skin))
    }

    /// The scene's cells for the search radius `radius` (m): anchored at
    /// the domain's centre, with its cell size and key width.
    pub fn cell_geometry_for(&self, radius: f64) -> CellGeometry {
        CellGeometry::new(
            0.5 * (self.domain.min + self.domain.max),
            radius,
            self.cell_size,
        )
        .with_key(self.key)
    }

    /// The step count after which frame `frame` is written, for a
    /// [`Cadence::Steps`] scene: 0 for frame 0 (the initial state), and
    /// `1 + frame * steps` after it (the course code's count). `None` for a
    /// [`Cadence::Interval`] scene.
    pub fn frame_step(&self, frame: u32) -> Option<u64> {
        match self.cadence {
            Cadence::Steps(_) if frame == 0 => Some(0),
            Cadence::Steps(n) => Some(1 + frame as u64 * n as u64),
            Cadence::Interval(_) => None,
        }
    }

    /// The speed of sound `c0` of the model (m/s).
    pub fn sound_speed(&self) -> f64 {
        self.model.sound_speed()
    }
}

/// The fraction of gravity applied at time `t` (s) with a ramp of `ramp`
/// seconds: `(1 + sin(pi (t / ramp - 1/2))) / 2` for `t < ramp`, else 1. It
/// rises from 0 to 1 with zero slope at both ends: the smooth start of the
/// hydrostatic tank of Adami, Hu & Adams (2012, J. Comput. Phys. 231, sec.
/// 4.1), so a fluid at rest density compresses under its weight slowly
/// against its acoustic period and starts no pressure wave.
pub fn gravity_ramp_factor(t: f64, ramp: f64) -> f64 {
    if t >= ramp {
        return 1.0;
    }
    0.5 * (1.0 + (std::f64::consts::PI * (t / ramp - 0.5)).sin())
}

/// The support radii a scene may use (m).
pub const H_RANGE: (f64, f64) = (1e-4, 1e3);

fn shape_label(s: ShapeName) -> &'static str {
    match s {
        ShapeName::Box => "box",
        ShapeName::Sphere => "sphere",
        ShapeName::Cylinder => "cylinder",
    }
}
