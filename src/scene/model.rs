//! Consumes a scene file's model keys (`model`, `k`, `mu`, `c0`, `alpha`,
//! `kernel`, `density`, `density_diffusion`, the surface tension) and produces the scene's [`Model`]: the
//! physics model with the parameters only it takes.

use super::file::{DensityName, ModelName, SceneFile};
use super::tension::Tension;
use super::validate::Validator;
use crate::error::SceneError;
use crate::kernel::KernelName;

/// The physics model a scene runs, with its own parameters.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Model {
    /// The classic course model: poly6 density, the combined pressure and
    /// viscosity pair force, leapfrog, damped reflecting walls.
    Course(CourseParams),
    /// Weakly compressible SPH (Monaghan 1994, 2005; Becker & Teschner
    /// 2007): a kernel of [`KernelName`], the Tait equation of state, the
    /// momentum-conserving pressure term, Monaghan's artificial viscosity,
    /// free-slip walls of mirror images, and surface tension.
    Wcsph(WcsphParams),
}

/// The course model's parameters.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CourseParams {
    /// Stiffness `k` (m^2/s^2) of the equation of state `p = k (rho -
    /// rho0)`, so that the speed of sound is `sqrt(k)`.
    pub stiffness: f64,
    /// Viscosity `mu` of the pair force.
    pub viscosity: f64,
}

/// `wcsph`'s parameters.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WcsphParams {
    /// Speed of sound `c0` of the Tait equation (m/s): given, or ten times
    /// the speed of a fall from the top of the fluid.
    pub sound_speed: f64,
    /// Monaghan's artificial viscosity coefficient `alpha`.
    pub alpha: f64,
    /// The smoothing kernel.
    pub kernel: KernelName,
    /// How the densities are found. Checkpoints written before the key
    /// existed ran the summation.
    #[serde(default)]
    pub density: DensityForm,
    /// Surface tension and the walls' adhesion.
    pub tension: Tension,
}

/// How `wcsph` finds its densities.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum DensityForm {
    /// `rho_i = m sum_j W_ij` every step.
    #[default]
    Summation,
    /// `d rho_i / dt` from the continuity equation, integrated with the
    /// positions, with the diffusive term of Fourtakas et al. (2019) of
    /// coefficient `delta` (0: none).
    Continuity {
        /// The diffusion coefficient `delta` of `delta h c0`.
        delta: f64,
    },
}

/// The density diffusion coefficient `delta` unless a scene sets one: the
/// value of Molteni & Colagrossi (2009) and of DualSPHysics' examples.
pub const DEFAULT_DENSITY_DIFFUSION: f64 = 0.1;

impl Model {
    /// The model's name in a scene file's `model`.
    pub fn name(&self) -> &'static str {
        match self {
            Model::Course(_) => "course",
            Model::Wcsph(_) => "wcsph",
        }
    }

    /// The speed of sound `c0` of the model (m/s). The course's equation of
    /// state `p = k (rho - rho0)` gives `c0 = sqrt(dp/drho) = sqrt(k)`.
    pub fn sound_speed(&self) -> f64 {
        match self {
            Model::Course(c) => c.stiffness.sqrt(),
            Model::Wcsph(w) => w.sound_speed,
        }
    }

    /// `wcsph`'s parameters, `None` for the course model.
    pub fn wcsph(&self) -> Option<&WcsphParams> {
        match self {
            Model::Wcsph(w) => Some(w),
            Model::Course(_) => None,
        }
    }

    /// The surface tension, zero for the course model.
    pub fn tension(&self) -> Tension {
        self.wcsph().map(|w| w.tension.clone()).unwrap_or_default()
    }
}

impl ModelName {
    /// The support radius `h` per lattice spacing of the model's fill: the
    /// course fills at `h / 1.3`, `wcsph`'s kernel reaches two spacings.
    pub(super) fn h_per_spacing(self) -> f64 {
        match self {
            ModelName::Course => 1.3,
            ModelName::Wcsph => 2.0,
        }
    }
}

/// The model keys of a scene file, checked: the model's name and the
/// parameters of both models (a scene switched from one model to the other
/// by `--set model=...` keeps the other model's keys, which are checked and
/// left unused).
pub(super) struct ModelKeys {
    pub name: ModelName,
    pub stiffness: f64,
    pub viscosity: f64,
    pub sound_speed: Option<f64>,
    pub alpha: f64,
    pub kernel: KernelName,
    pub density: DensityForm,
}

impl ModelKeys {
    /// The model, with the speed of sound `default_c0` gives when `c0` is
    /// not set, and `tension` (already checked against the model).
    pub(super) fn into_model(self, default_c0: impl FnOnce() -> f64, tension: Tension) -> Model {
        match self.name {
            ModelName::Course => Model::Course(CourseParams {
                stiffness: self.stiffness,
                viscosity: self.viscosity,
            }),
            ModelName::Wcsph => Model::Wcsph(WcsphParams {
                sound_speed: self.sound_speed.unwrap_or_else(default_c0),
                alpha: self.alpha,
                kernel: self.kernel,
                density: self.density,
                tension,
            }),
        }
    }
}

impl Validator<'_> {
    /// `model`, `k`, `mu`, `c0`, `alpha` and `kernel` (only with `wcsph`).
    pub(super) fn model_keys(&self, f: &mut SceneFile) -> Result<ModelKeys, SceneError> {
        let name = f.model.as_ref().map_or(ModelName::Course, |m| *m.get_ref());
        let stiffness = self.in_closed("k", f.k.take(), 1000.0, 0.0, f64::MAX)?;
        let viscosity = self.in_closed("mu", f.mu.take(), 0.1, 0.0, f64::MAX)?;
        let sound_speed = match f.c0.take() {
            None => None,
            c0 => Some(self.positive("c0", c0, 0.0)?),
        };
        let alpha = self.in_closed("alpha", f.alpha.take(), 0.05, 0.0, 10.0)?;
        let kernel = match f.kernel.take() {
            Some(k) if name == ModelName::Course => {
                return Err(self.error(
                    k.span(),
                    "`kernel` chooses the kernel of `model = \"wcsph\"`; the course model's is \
                     poly6"
                        .into(),
                ));
            }
            k => k.map(|k| k.into_inner()).unwrap_or_default(),
        };
        let density = self.density_keys(name, f)?;
        Ok(ModelKeys {
            name,
            stiffness,
            viscosity,
            sound_speed,
            alpha,
            kernel,
            density,
        })
    }

    /// `density` and `density_diffusion` (only with `wcsph`; the diffusion
    /// only with the continuity density).
    fn density_keys(&self, name: ModelName, f: &mut SceneFile) -> Result<DensityForm, SceneError> {
        let form = f.density.take();
        let diffusion = f.density_diffusion.take();
        if name == ModelName::Course
            && let Some(span) = form
                .as_ref()
                .map(|k| k.span())
                .or(diffusion.as_ref().map(|d| d.span()))
        {
            return Err(self.error(
                span,
                "`density` and `density_diffusion` choose how `model = \"wcsph\"` finds its \
                 densities; the course model sums them"
                    .into(),
            ));
        }
        let form = form.map_or(DensityName::Summation, |f| f.into_inner());
        match form {
            DensityName::Summation => match diffusion {
                Some(d) => Err(self.error(
                    d.span(),
                    "`density_diffusion` is a term of the continuity density: it needs \
                     `density = \"continuity\"`"
                        .into(),
                )),
                None => Ok(DensityForm::Summation),
            },
            DensityName::Continuity => {
                let delta = self.in_closed(
                    "density_diffusion",
                    diffusion,
                    DEFAULT_DENSITY_DIFFUSION,
                    0.0,
                    1.0,
                )?;
                Ok(DensityForm::Continuity { delta })
            }
        }
    }
}
