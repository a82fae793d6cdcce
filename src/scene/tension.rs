//! Consumes a scene file's `surface_tension`, `domain.adhesion` and the
//! validated solids and produces the scene's [`Tension`]: surface tension
//! only with `wcsph`, adhesion only with surface tension and only on
//! reflecting sides.

use std::ops::Range;

use super::file::S;
use super::validate::Validator;
use super::{Domain, Model, Num, TimeStep, Wall};
use crate::error::SceneError;
use crate::solids::Solid;

/// Surface tension and the walls' adhesion ([`crate::tension`]).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Tension {
    /// Surface tension coefficient `sigma` (N/m); 0 for none.
    pub surface_tension: f64,
    /// Adhesion of each side in `[0, 1]` (x_min, x_max, ..., z_max): the
    /// pull of the wall over the fluid's own cohesion; the mean-field
    /// contact angle is `acos(2 a - 1)`.
    pub wall_adhesion: [f64; 6],
}

const SIDES: [&str; 6] = ["x_min", "x_max", "y_min", "y_max", "z_min", "z_max"];

impl Validator<'_> {
    /// `surface_tension` and `domain.adhesion`, checked against the model,
    /// the sides' rules and the solids' adhesion.
    pub(super) fn tension(
        &self,
        model: Model,
        surface_tension: Option<S<f64>>,
        adhesion: Option<S<toml::Value>>,
        (domain, solids): (&Domain, &[Solid]),
        (rho0, h, time_step): (f64, f64, TimeStep),
    ) -> Result<Tension, SceneError> {
        let span = surface_tension.as_ref().map(|s| s.span());
        let sigma = self.in_closed("surface_tension", surface_tension, 0.0, 0.0, f64::MAX)?;
        if sigma > 0.0 && model == Model::Course {
            return Err(self.error(
                span.clone().unwrap_or_default(),
                "`surface_tension` needs `model = \"wcsph\"`: the course model has no surface \
                 tension"
                    .into(),
            ));
        }
        if let (TimeStep::Fixed(dt), true) = (time_step, sigma > 0.0) {
            let limit = crate::tension::capillary_limit(rho0, 0.5 * h, sigma);
            if dt > limit {
                return Err(self.error(
                    span.clone().unwrap_or_default(),
                    format!(
                        "`dt` = {} s exceeds the capillary limit sqrt(rho0 (h/2)^3 / (2 pi \
                         surface_tension)) = {} s (Brackbill et al. 1992): set a smaller `dt` or \
                         `dt = \"auto\"`",
                        Num(dt),
                        Num(limit)
                    ),
                ));
            }
        }
        let wall_adhesion = match adhesion {
            None => [0.0; 6],
            Some(a) => self.wall_adhesion(a, domain)?,
        };
        let adhering =
            wall_adhesion.iter().any(|&a| a > 0.0) || solids.iter().any(|s| s.adhesion > 0.0);
        if adhering && sigma == 0.0 {
            return Err(self.source.general(
                "adhesion scales the fluid's cohesion, so it needs `surface_tension` > 0 (N/m; \
                 water 0.0728)"
                    .into(),
            ));
        }
        Ok(Tension {
            surface_tension: sigma,
            wall_adhesion,
        })
    }

    /// `domain.adhesion`: a number in `[0, 1]` for every reflecting side, or
    /// a table with `default` and the sides; an open side cannot adhere.
    fn wall_adhesion(&self, a: S<toml::Value>, domain: &Domain) -> Result<[f64; 6], SceneError> {
        let span = a.span();
        let mut sides = [0.0; 6];
        let explicit = match a.get_ref() {
            toml::Value::Table(t) => {
                if let Some(bad) = t
                    .keys()
                    .find(|k| *k != "default" && !SIDES.contains(&k.as_str()))
                {
                    return Err(self.error(
                        span,
                        format!(
                            "`domain.adhesion` has no side `{bad}`; the sides are default, {}",
                            SIDES.join(", ")
                        ),
                    ));
                }
                let default = match t.get("default") {
                    Some(v) => self.adhesion_value("domain.adhesion.default", v, &span)?,
                    None => 0.0,
                };
                let mut explicit = [false; 6];
                for (w, side) in SIDES.iter().enumerate() {
                    sides[w] = match t.get(*side) {
                        Some(v) => {
                            explicit[w] = true;
                            self.adhesion_value(&format!("domain.adhesion.{side}"), v, &span)?
                        }
                        None if domain.walls[w] == Wall::Reflect => default,
                        None => 0.0,
                    };
                }
                explicit
            }
            v => {
                let value = self.adhesion_value("domain.adhesion", v, &span)?;
                for (w, side) in sides.iter_mut().enumerate() {
                    if domain.walls[w] == Wall::Reflect {
                        *side = value;
                    }
                }
                [false; 6]
            }
        };
        if let Some(w) =
            (0..6).find(|&w| explicit[w] && domain.walls[w] == Wall::Open && sides[w] > 0.0)
        {
            return Err(self.error(
                span,
                format!(
                    "`domain.adhesion.{}` is set, but that side is open: only a reflecting side \
                     can adhere",
                    SIDES[w]
                ),
            ));
        }
        Ok(sides)
    }

    fn adhesion_value(
        &self,
        key: &str,
        v: &toml::Value,
        span: &Range<usize>,
    ) -> Result<f64, SceneError> {
        let x = match v {
            toml::Value::Float(x) => *x,
            toml::Value::Integer(i) => *i as f64,
            other => {
                return Err(self.error(
                    span.clone(),
                    format!("`{key}` must be a number in [0, 1], got {other}"),
                ));
            }
        };
        if !(0.0..=1.0).contains(&x) {
            return Err(self.error(
                span.clone(),
                format!("`{key}` must lie in [0, 1], got {}", Num(x)),
            ));
        }
        Ok(x)
    }
}
