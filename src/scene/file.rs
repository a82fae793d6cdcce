//! Consumes the text of a scene file and produces its serde mirror: every key
//! as written, with its position in the file, before any rule is checked.

use serde::Deserialize;
use toml::Spanned;

use super::output::{Compression, Encoding};
use crate::hash::CellSize;
use crate::hash::table::{HashFunction, Probing};
use crate::kernel::KernelName;

/// A value with the byte range it was read from.
pub type S<T> = Spanned<T>;

/// The top level of a scene file. Every key is optional; `scenes/README.md`
/// documents each with its unit and default.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    pub name: Option<S<String>>,
    pub description: Option<S<String>>,
    pub model: Option<S<ModelName>>,
    pub h: Option<S<f64>>,
    pub dt: Option<S<DtFile>>,
    pub cfl: Option<S<f64>>,
    pub rho0: Option<S<f64>>,
    pub k: Option<S<f64>>,
    pub mu: Option<S<f64>>,
    pub c0: Option<S<f64>>,
    pub alpha: Option<S<f64>>,
    pub kernel: Option<S<KernelName>>,
    pub density: Option<S<DensityName>>,
    pub density_diffusion: Option<S<f64>>,
    pub surface_tension: Option<S<f64>>,
    pub tension_model: Option<S<TensionModelName>>,
    pub mass: Option<S<f64>>,
    pub gravity: Option<S<[f64; 3]>>,
    pub gravity_ramp: Option<S<f64>>,
    pub restitution: Option<S<f64>>,
    pub spacing: Option<S<f64>>,
    pub lattice: Option<S<LatticeName>>,
    pub cell_size: Option<S<CellSize>>,
    pub skin: Option<S<f64>>,
    pub frames: Option<S<i64>>,
    pub steps_per_frame: Option<S<i64>>,
    pub frame_interval: Option<S<f64>>,
    pub probe_interval: Option<S<f64>>,
    pub domain: Option<S<DomainFile>>,
    pub hash: Option<S<HashFile>>,
    pub output: Option<S<OutputFile>>,
    #[serde(default)]
    pub body: Vec<S<BodyFile>>,
    #[serde(default)]
    pub solid: Vec<S<SolidFile>>,
    #[serde(default)]
    pub emitter: Vec<S<EmitterFile>>,
    #[serde(default)]
    pub sink: Vec<S<SinkFile>>,
    #[serde(default)]
    pub probe: Vec<S<ProbeFile>>,
    #[serde(default)]
    pub gauge: Vec<S<GaugeFile>>,
}

/// One `[[probe]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeFile {
    pub name: Option<S<String>>,
    pub position: Option<S<[f64; 3]>>,
    pub filter: Option<S<f64>>,
}

/// One `[[gauge]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaugeFile {
    pub name: Option<S<String>>,
    pub position: Option<S<[f64; 3]>>,
}

/// One `[[sink]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SinkFile {
    pub min: S<[f64; 3]>,
    pub max: S<[f64; 3]>,
}

/// One `[[emitter]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmitterFile {
    pub shape: S<OpeningName>,
    pub center: Option<S<[f64; 3]>>,
    pub normal: Option<S<[f64; 3]>>,
    pub radius: Option<S<f64>>,
    pub width: Option<S<f64>>,
    pub height: Option<S<f64>>,
    pub up: Option<S<[f64; 3]>>,
    pub speed: Option<S<f64>>,
    pub start: Option<S<f64>>,
    pub stop: Option<S<f64>>,
}

/// The opening of an emitter.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum OpeningName {
    /// A disc.
    Disc,
    /// A rectangle.
    Rectangle,
}

/// `dt`: seconds, or the word `auto`.
#[derive(Debug, Deserialize)]
#[serde(untagged)]
pub enum DtFile {
    Seconds(f64),
    Word(String),
}

/// The physics model.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ModelName {
    /// The classic course model (`docs/course-model.md`).
    Course,
    /// Standard weakly compressible SPH.
    Wcsph,
}

/// Which forces carry the surface tension ([`crate::tension`]).
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum TensionModelName {
    /// The surface stress with a share of pair cohesion.
    Stress,
    /// The pair cohesion alone.
    Pairwise,
}

/// How `wcsph` finds its densities (`density`).
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum DensityName {
    /// Summed over the neighbours every step.
    Summation,
    /// Integrated from the continuity equation.
    Continuity,
}

/// How lattice coordinates are generated.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum LatticeName {
    /// `x += spacing` accumulated in `f32` from the domain's minimum corner,
    /// as the course code does (it decides the particle count at small `h`).
    Course,
    /// `min + i * spacing` in `f64`: exact at any distance from the origin.
    Exact,
    /// `min + (i + 1/2) * spacing` in `f64`: each particle centred in its
    /// own cube of the lattice, half a spacing from the walls.
    Staggered,
}

/// `[domain]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DomainFile {
    pub min: Option<S<[f64; 3]>>,
    pub max: Option<S<[f64; 3]>>,
    /// A rule name for all sides, or a table of sides: checked by hand, so
    /// that the message can name the side and the rule.
    pub walls: Option<S<toml::Value>>,
    /// Likewise, `"free"` or `"no_slip"`.
    pub slip: Option<S<toml::Value>>,
    /// A number for all sides, or a table of sides.
    pub adhesion: Option<S<toml::Value>>,
}

/// `[hash]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HashFile {
    pub function: Option<HashFunction>,
    pub probing: Option<Probing>,
    pub max_load: Option<S<f64>>,
    /// `"auto"`, `"64"` or `"128"` (or the numbers 64 and 128, as `--set
    /// hash.key=128` gives): checked by hand, so that the message can name
    /// the choices.
    pub key: Option<S<toml::Value>>,
}

/// `[output]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputFile {
    pub compression: Option<S<Compression>>,
    pub encoding: Option<S<Encoding>>,
    pub arrays: Option<S<Vec<S<String>>>>,
}

/// One `[[body]]`: the keys of every shape; the validation checks that the
/// shape's own keys are present and no other shape's.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyFile {
    pub shape: S<ShapeName>,
    pub min: Option<S<[f64; 3]>>,
    pub max: Option<S<[f64; 3]>>,
    pub center: Option<S<[f64; 3]>>,
    pub radius: Option<S<f64>>,
    pub axis: Option<S<AxisName>>,
    pub length: Option<S<f64>>,
    pub velocity: Option<S<[f64; 3]>>,
}

/// The shape of a fluid body.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ShapeName {
    /// Axis-aligned box `min <= x < max`.
    Box,
    /// Ball `|x - center| < radius`.
    Sphere,
    /// Cylinder along `axis` through `center`, `radius` and total `length`.
    Cylinder,
}

/// A coordinate axis.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum AxisName {
    /// x
    X,
    /// y
    Y,
    /// z
    Z,
}

/// One `[[solid]]`: the keys of every solid shape; the validation checks
/// that the shape's own keys are present and no other shape's.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolidFile {
    pub name: Option<S<String>>,
    pub shape: S<SolidShapeName>,
    pub min: Option<S<[f64; 3]>>,
    pub max: Option<S<[f64; 3]>>,
    pub center: Option<S<[f64; 3]>>,
    pub radius: Option<S<f64>>,
    pub axis: Option<S<[f64; 3]>>,
    pub length: Option<S<f64>>,
    pub rotate: Option<S<[f64; 3]>>,
    pub file: Option<S<String>>,
    pub scale: Option<S<ScaleFile>>,
    pub translate: Option<S<[f64; 3]>>,
    pub slip: Option<S<SlipName>>,
    pub adhesion: Option<S<f64>>,
    pub velocity: Option<S<[f64; 3]>>,
    pub angular_velocity: Option<S<[f64; 3]>>,
    pub rotation_center: Option<S<[f64; 3]>>,
    pub oscillation_amplitude: Option<S<[f64; 3]>>,
    pub oscillation_period: Option<S<f64>>,
}

/// The shape of a solid.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum SolidShapeName {
    /// A box `min`..`max`, optionally turned by `rotate` about its centre.
    Box,
    /// A ball.
    Sphere,
    /// A cylinder along any `axis` vector.
    Cylinder,
    /// A triangle mesh read from `file` (OBJ or STL).
    Mesh,
}

/// A mesh's `scale`: one factor, or one per axis.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(untagged)]
pub enum ScaleFile {
    Uniform(f64),
    PerAxis([f64; 3]),
}

/// A solid's tangential condition.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum SlipName {
    /// No friction.
    Free,
    /// The fluid sticks to the surface.
    NoSlip,
}
