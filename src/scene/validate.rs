//! Consumes a scene file's serde mirror and produces the validated [`Scene`]: every rule
//! checked once, one concern per method, each error naming the key and its place.

use std::ops::Range;

use glam::DVec3;

use super::file::{
    AxisName, BodyFile, DomainFile, DtFile, HashFile, LatticeName, ModelName, S, SceneFile,
    ShapeName,
};
use super::{
    Body, COURSE_LATTICE_MAX_STEPS, Cadence, DEFAULT_SKIN, H_RANGE, Lattice, Num, Scene, TimeStep,
    Vector, fill, overrides, shape_label,
};
use crate::error::SceneError;
use crate::geometry::{Domain, SIDES, Shape, Slip, Wall, corners};
use crate::hash::table::{MAX_LOAD_LIMIT, TableConfig};
use crate::hash::{CellGeometry, CellSize, KeyWidth, WIDE_CELL_LIMIT, WIDE_MAX_CELLS, morton};
use crate::sources::Emitter;

/// The keys of how particles move, checked.
struct MotionKeys {
    time_step: TimeStep,
    mass: Option<f64>,
    gravity: DVec3,
    gravity_ramp: f64,
    restitution: f64,
}

/// The keys of the lattice, the hash's cells and the frames, checked.
struct LayoutKeys {
    lattice: Lattice,
    lattice_span: Option<Range<usize>>,
    cell_size: CellSize,
    skin: f64,
    frames: u32,
    cadence: Cadence,
}

/// The checks of one scene text, with its source for error places.
pub(super) struct Validator<'a> {
    pub(super) source: &'a overrides::Source,
}

impl Validator<'_> {
    pub(super) fn error(&self, span: Range<usize>, message: String) -> SceneError {
        self.source.error(span, message)
    }

    pub(super) fn finite<T: Copy>(
        &self,
        key: &str,
        v: &S<T>,
        values: &[f64],
    ) -> Result<(), SceneError> {
        match values.iter().find(|x| !x.is_finite()) {
            Some(bad) => Err(self.error(
                v.span(),
                format!("`{key}` must be finite, got {}", Num(*bad)),
            )),
            None => Ok(()),
        }
    }

    pub(super) fn positive(
        &self,
        key: &str,
        v: Option<S<f64>>,
        default: f64,
    ) -> Result<f64, SceneError> {
        let Some(v) = v else { return Ok(default) };
        let x = *v.get_ref();
        self.finite(key, &v, &[x])?;
        if x <= 0.0 {
            return Err(self.error(v.span(), format!("`{key}` must be > 0, got {}", Num(x))));
        }
        Ok(x)
    }

    pub(super) fn in_closed(
        &self,
        key: &str,
        v: Option<S<f64>>,
        default: f64,
        lo: f64,
        hi: f64,
    ) -> Result<f64, SceneError> {
        let Some(v) = v else { return Ok(default) };
        let x = *v.get_ref();
        self.finite(key, &v, &[x])?;
        if !(lo..=hi).contains(&x) {
            let rule = if hi == f64::MAX {
                format!("be >= {}", Num(lo))
            } else {
                format!("lie in [{}, {}]", Num(lo), Num(hi))
            };
            return Err(self.error(v.span(), format!("`{key}` must {rule}, got {}", Num(x))));
        }
        Ok(x)
    }

    pub(super) fn vector(&self, key: &str, v: &S<[f64; 3]>) -> Result<DVec3, SceneError> {
        self.finite(key, v, v.get_ref())?;
        Ok(DVec3::from_array(*v.get_ref()))
    }

    pub(super) fn count(
        &self,
        key: &str,
        v: Option<S<i64>>,
        default: u32,
    ) -> Result<u32, SceneError> {
        let Some(v) = v else { return Ok(default) };
        let x = *v.get_ref();
        if x < 1 || x > u32::MAX as i64 {
            return Err(self.error(
                v.span(),
                format!(
                    "`{key}` must be a whole number from 1 to {}, got {x}",
                    u32::MAX
                ),
            ));
        }
        Ok(x as u32)
    }

    /// The whole scene, one concern at a time.
    pub(super) fn scene(&self, mut f: SceneFile, default_name: &str) -> Result<Scene, SceneError> {
        let name = self.name(f.name.take(), default_name)?;
        let model_name = f.model.as_ref().map_or(ModelName::Course, |m| *m.get_ref());
        let (h, spacing) = self.resolution(model_name, f.h.take(), f.spacing.take())?;
        let rho0 = self.positive("rho0", f.rho0.take(), 1000.0)?;
        let keys = self.model_keys(&mut f)?;
        let motion = self.motion_keys(&mut f, keys.stiffness)?;
        let layout = self.layout_keys(&mut f)?;
        let domain_span = f.domain.as_ref().map(|d| d.span());
        let adhesion = f.domain.as_mut().and_then(|d| d.get_mut().adhesion.take());
        let domain = self.domain(f.domain.take())?;
        let (hash, key_choice) = self.hash(f.hash.take())?;
        let key = self.key_width(&domain, domain_span, h, layout.cell_size, key_choice)?;
        if layout.lattice == Lattice::Course {
            self.check_course_lattice(&domain, spacing, layout.lattice_span.clone())?;
        }
        if f.body.is_empty() && f.emitter.is_empty() {
            return Err(self.source.general(
                "the scene has no `[[body]]` and no `[[emitter]]`, so no particles: add at least one"
                    .into(),
            ));
        }
        let output = self.output(f.output.take())?;
        let solids = self.solids(std::mem::take(&mut f.solid), &domain)?;
        let tension = self.tension(
            model_name,
            (f.surface_tension.take(), f.tension_model.take()),
            adhesion,
            (&domain, &solids),
            (rho0, h, motion.time_step),
        )?;
        let sinks = self.sinks(std::mem::take(&mut f.sink), &domain)?;
        let emitters = self.emitters(
            std::mem::take(&mut f.emitter),
            &domain,
            &solids,
            &sinks,
            (spacing, h),
        )?;
        let (bodies, spans) = self.bodies(std::mem::take(&mut f.body), &domain)?;
        let probes = self.probes(
            (std::mem::take(&mut f.probe), std::mem::take(&mut f.gauge)),
            f.probe_interval.take(),
            &domain,
            motion.gravity,
        )?;
        let gravity = motion.gravity;
        let model = keys.into_model(
            || default_sound_speed(gravity, &domain, &bodies, &emitters),
            tension,
        );
        let scene = Scene {
            name,
            description: f.description.map(|d| d.into_inner()).unwrap_or_default(),
            origin: self.source.origin.clone(),
            model,
            support_radius: h,
            time_step: motion.time_step,
            rest_density: rho0,
            mass: motion.mass,
            gravity,
            gravity_ramp: motion.gravity_ramp,
            restitution: motion.restitution,
            spacing,
            lattice: layout.lattice,
            cell_size: layout.cell_size,
            skin: layout.skin,
            frames: layout.frames,
            cadence: layout.cadence,
            domain,
            hash,
            key,
            bodies,
            solids,
            emitters,
            sinks,
            output,
            probes,
        };
        fill::check(&scene).map_err(|e| self.error(spans[e.body].clone(), e.message))?;
        Ok(scene)
    }

    /// `dt`, `cfl`, `mass`, `gravity`, `gravity_ramp` and `restitution`:
    /// how the particles move, whatever the model.
    fn motion_keys(&self, f: &mut SceneFile, k: f64) -> Result<MotionKeys, SceneError> {
        let time_step = self.time_step(f.dt.take(), f.cfl.take(), k)?;
        let mass = match f.mass.take() {
            None => None,
            some => Some(self.positive("mass", some, 1.0)?),
        };
        let gravity = match &f.gravity {
            Some(g) => self.vector("gravity", g)?,
            None => DVec3::new(0.0, -9.8, 0.0),
        };
        Ok(MotionKeys {
            time_step,
            mass,
            gravity,
            gravity_ramp: self.in_closed(
                "gravity_ramp",
                f.gravity_ramp.take(),
                0.0,
                0.0,
                f64::MAX,
            )?,
            restitution: self.in_closed("restitution", f.restitution.take(), 0.75, 0.0, 1.0)?,
        })
    }

    /// `lattice`, `cell_size`, `skin`, `frames` and the frame cadence.
    fn layout_keys(&self, f: &mut SceneFile) -> Result<LayoutKeys, SceneError> {
        let lattice_span = f.lattice.as_ref().map(|l| l.span());
        let lattice = match f.lattice.as_ref().map(|l| *l.get_ref()) {
            None | Some(LatticeName::Course) => Lattice::Course,
            Some(LatticeName::Exact) => Lattice::Exact,
            Some(LatticeName::Staggered) => Lattice::Staggered,
        };
        Ok(LayoutKeys {
            lattice,
            lattice_span,
            cell_size: f
                .cell_size
                .as_ref()
                .map(|c| *c.get_ref())
                .unwrap_or_default(),
            skin: self.in_closed("skin", f.skin.take(), DEFAULT_SKIN, 0.0, 1.0)?,
            frames: self.count("frames", f.frames.take(), 120)?,
            cadence: self.cadence(f.steps_per_frame.take(), f.frame_interval.take())?,
        })
    }

    /// The `[[body]]` entries, with where each was written.
    fn bodies(
        &self,
        files: Vec<S<BodyFile>>,
        domain: &Domain,
    ) -> Result<(Vec<Body>, Vec<Range<usize>>), SceneError> {
        let mut bodies = Vec::new();
        let mut spans = Vec::new();
        for (i, b) in files.into_iter().enumerate() {
            let span = b.span();
            bodies.push(self.body(i, b.into_inner(), span.clone(), domain)?);
            spans.push(span);
        }
        Ok((bodies, spans))
    }

    /// `name`, or the file's stem made safe for file names.
    fn name(&self, name: Option<S<String>>, default_name: &str) -> Result<String, SceneError> {
        let Some(n) = name else {
            return Ok(default_name
                .chars()
                .map(|c| {
                    if c.is_ascii_alphanumeric() || c == '-' {
                        c
                    } else {
                        '_'
                    }
                })
                .collect());
        };
        let s = n.get_ref().clone();
        let safe = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '-';
        if s.is_empty() || !s.chars().all(safe) {
            return Err(self.error(
                n.span(),
                format!("`name` must be letters, digits, `_` or `-`, got {s:?}"),
            ));
        }
        Ok(s)
    }

    /// `h` and `spacing`: either one follows from the other (the course fills at `h / 1.3`;
    /// `wcsph`'s kernel reaches two spacings).
    fn resolution(
        &self,
        model: ModelName,
        h: Option<S<f64>>,
        spacing: Option<S<f64>>,
    ) -> Result<(f64, f64), SceneError> {
        let spacing_per_h = model.h_per_spacing();
        let given_spacing = match spacing {
            None => None,
            s => Some(self.positive("spacing", s, 0.0)?),
        };
        let h_default = given_spacing.map_or(0.05, |s| s * spacing_per_h);
        let h_span = h.as_ref().map(|v| v.span());
        let h = self.positive("h", h, h_default)?;
        // The kernels' constants (`h^-9` of poly6) are `f32`: outside this
        // range they overflow or vanish.
        if !(H_RANGE.0..=H_RANGE.1).contains(&h) {
            let message = format!(
                "`h` must lie in [{}, {}] m (the kernel constants are f32), got {}",
                Num(H_RANGE.0),
                Num(H_RANGE.1),
                Num(h)
            );
            return Err(self.at_or_general(h_span, message));
        }
        Ok((h, given_spacing.unwrap_or(h / spacing_per_h)))
    }

    /// An error at `span` when there is one, else about the scene as a whole.
    fn at_or_general(&self, span: Option<Range<usize>>, message: String) -> SceneError {
        match span {
            Some(span) => self.error(span, message),
            None => self.source.general(message),
        }
    }

    /// `dt` (seconds or `"auto"`) with `cfl`; `"auto"` needs a speed of sound (`k > 0`).
    fn time_step(
        &self,
        dt: Option<S<DtFile>>,
        cfl: Option<S<f64>>,
        k: f64,
    ) -> Result<TimeStep, SceneError> {
        let cfl_span = cfl.as_ref().map(|c| c.span());
        let cfl = self.in_closed("cfl", cfl, 0.25, 0.0, 1.0)?;
        if cfl == 0.0 {
            return Err(self.error(cfl_span.unwrap(), "`cfl` must be > 0, got 0".into()));
        }
        let Some(dt) = dt else {
            return Ok(TimeStep::Fixed(1e-4));
        };
        let span = dt.span();
        match dt.into_inner() {
            DtFile::Seconds(x) => Ok(TimeStep::Fixed(self.positive(
                "dt",
                Some(S::new(span, x)),
                0.0,
            )?)),
            DtFile::Word(w) if w == "auto" && k == 0.0 => Err(self.error(
                span,
                "`dt = \"auto\"` needs a positive speed of sound, but `k = 0` gives none: set \
                 `k` > 0 or a fixed `dt`"
                    .into(),
            )),
            DtFile::Word(w) if w == "auto" => Ok(TimeStep::Auto { cfl }),
            DtFile::Word(w) => Err(self.error(
                span,
                format!("`dt` must be a time in seconds or \"auto\", got {w:?}"),
            )),
        }
    }

    /// `steps_per_frame` or `frame_interval`, not both.
    fn cadence(
        &self,
        steps: Option<S<i64>>,
        interval: Option<S<f64>>,
    ) -> Result<Cadence, SceneError> {
        match (steps, interval) {
            (Some(steps), Some(interval)) => Err(self.error(
                interval.span(),
                format!(
                    "give `steps_per_frame` (here {}) or `frame_interval`, not both",
                    steps.get_ref()
                ),
            )),
            (None, Some(interval)) => Ok(Cadence::Interval(self.positive(
                "frame_interval",
                Some(interval),
                0.0,
            )?)),
            (steps, None) => Ok(Cadence::Steps(self.count("steps_per_frame", steps, 100)?)),
        }
    }

    /// `[hash]`: function, probing and maximum load of the cell table, and
    /// the key width asked for (`None` for `"auto"`).
    fn hash(&self, hf: Option<S<HashFile>>) -> Result<(TableConfig, Option<KeyWidth>), SceneError> {
        let defaults = TableConfig::default();
        let Some(hf) = hf else {
            return Ok((defaults, None));
        };
        let hf = hf.into_inner();
        let key = match hf.key {
            None => None,
            Some(k) => {
                let span = k.span();
                match k.get_ref() {
                    toml::Value::String(s) if s == "auto" => None,
                    toml::Value::String(s) if s == "64" => Some(KeyWidth::Narrow),
                    toml::Value::String(s) if s == "128" => Some(KeyWidth::Wide),
                    toml::Value::Integer(64) => Some(KeyWidth::Narrow),
                    toml::Value::Integer(128) => Some(KeyWidth::Wide),
                    v => {
                        return Err(self.error(
                            span,
                            format!("`hash.key` must be \"auto\", \"64\" or \"128\", got {v}"),
                        ));
                    }
                }
            }
        };
        let max_load = match hf.max_load {
            None => defaults.max_load,
            Some(m) => {
                let x = *m.get_ref();
                if !(x > 0.0 && x <= MAX_LOAD_LIMIT) {
                    return Err(self.error(
                        m.span(),
                        format!("`hash.max_load` must lie in (0, {MAX_LOAD_LIMIT}], got {x}"),
                    ));
                }
                x
            }
        };
        let config = TableConfig {
            hash: hf.function.unwrap_or(defaults.hash),
            probing: hf.probing.unwrap_or(defaults.probing),
            max_load,
        };
        Ok((config, key))
    }

    /// The width of the cell keys: 64 bits when every cell of the domain
    /// (at the smallest cells a run uses, of radius `h`) has a narrow key
    /// and 128 was not asked for, else 128 when it has a wide one and 64
    /// was not asked for; otherwise an error naming the axis and the limit.
    fn key_width(
        &self,
        domain: &Domain,
        span: Option<Range<usize>>,
        h: f64,
        cell_size: CellSize,
        asked: Option<KeyWidth>,
    ) -> Result<KeyWidth, SceneError> {
        let narrow = CellGeometry::new(0.5 * (domain.min + domain.max), h, cell_size);
        let fits = |g: CellGeometry| g.check_box(domain.min, domain.max);
        let width = match (asked, fits(narrow)) {
            (Some(w), _) => w,
            (None, Ok(())) => return Ok(KeyWidth::Narrow),
            (None, Err(_)) => KeyWidth::Wide,
        };
        let geometry = narrow.with_key(width);
        let Err((axis, coordinate, cell)) = fits(geometry) else {
            return Ok(width);
        };
        let limit = match width {
            KeyWidth::Narrow => format!(
                "64-bit keys hold {} cells per axis (cells {} to {} around the domain centre, \
                 one kept free on each side); leave `hash.key` at \"auto\" for 128-bit keys,",
                1u64 << morton::BITS_PER_AXIS,
                morton::MIN_CELL + 1,
                morton::MAX_CELL - 1
            ),
            KeyWidth::Wide => format!(
                "128-bit keys reach {WIDE_MAX_CELLS} cells per axis (cells {} to \
                 {WIDE_CELL_LIMIT} around the domain centre, where f64 cell coordinates stay \
                 exact enough);",
                -WIDE_CELL_LIMIT
            ),
        };
        let message = format!(
            "the domain is too large for the spatial hash: on axis {}, {} m lies in cell {cell} \
             of side {} m, but {limit} use a smaller domain or a larger `h`",
            ["x", "y", "z"][axis],
            Num(coordinate),
            Num(geometry.cell_side),
        );
        Err(self.at_or_general(span, message))
    }

    /// Checks that the `course` lattice's `f32` accumulation stays accurate across the domain.
    fn check_course_lattice(
        &self,
        domain: &Domain,
        spacing: f64,
        span: Option<Range<usize>>,
    ) -> Result<(), SceneError> {
        let steps = ((domain.max - domain.min) / spacing).max_element();
        if steps <= COURSE_LATTICE_MAX_STEPS {
            return Ok(());
        }
        let message = format!(
            "`lattice = \"course\"` accumulates coordinates in f32 and allows at most \
             {COURSE_LATTICE_MAX_STEPS} spacings across the domain, got {}; set \
             `lattice = \"exact\"`",
            Num(steps.round())
        );
        Err(self.at_or_general(span, message))
    }

    fn domain(&self, d: Option<S<DomainFile>>) -> Result<Domain, SceneError> {
        let Some(d) = d else {
            return Ok(Domain {
                min: DVec3::ZERO,
                max: DVec3::ONE,
                walls: [Wall::Reflect; 6],
                slip: [Slip::Free; 6],
            });
        };
        let span = d.span();
        let d = d.into_inner();
        let min = match &d.min {
            Some(v) => self.vector("domain.min", v)?,
            None => DVec3::ZERO,
        };
        let max = match &d.max {
            Some(v) => self.vector("domain.max", v)?,
            None => DVec3::ONE,
        };
        if let Some(axis) = (0..3).find(|&a| min[a] >= max[a]) {
            let a = ["x", "y", "z"][axis];
            return Err(self.error(
                d.max.as_ref().map(|m| m.span()).unwrap_or(span),
                format!(
                    "`domain.max` must exceed `domain.min` on every axis, but on {a} max = {} \
                     and min = {}",
                    max[axis], min[axis]
                ),
            ));
        }
        let walls = match d.walls {
            None => [Wall::Reflect; 6],
            Some(w) => self.per_side(
                "domain.walls",
                w,
                &[("reflect", Wall::Reflect), ("open", Wall::Open)],
                Wall::Reflect,
            )?,
        };
        let slip = match d.slip {
            None => [Slip::Free; 6],
            Some(w) => self.per_side(
                "domain.slip",
                w,
                &[("free", Slip::Free), ("no_slip", Slip::NoSlip)],
                Slip::Free,
            )?,
        };
        Ok(Domain {
            min,
            max,
            walls,
            slip,
        })
    }

    /// A per-side setting `key`: one of `options` for all six sides, or a
    /// table with `default` and the sides `x_min` ... `z_max`.
    pub(super) fn per_side<T: Copy>(
        &self,
        key: &str,
        w: S<toml::Value>,
        options: &[(&str, T)],
        default: T,
    ) -> Result<[T; 6], SceneError> {
        let span = w.span();
        let names: Vec<String> = options.iter().map(|(n, _)| format!("\"{n}\"")).collect();
        self.per_side_with(key, w, default, |key: &str, v: &toml::Value| {
            options
                .iter()
                .find(|(n, _)| v.as_str() == Some(n))
                .map(|&(_, t)| t)
                .ok_or_else(|| {
                    self.error(
                        span.clone(),
                        format!("`{key}` must be {}, got {v}", names.join(" or ")),
                    )
                })
        })
    }

    /// A per-side setting `key` read by `choose` (called with the key as
    /// written, e.g. `domain.walls.x_min`, and the value): one value for all
    /// six sides, or a table with `default` and the sides [`SIDES`].
    pub(super) fn per_side_with<T: Copy>(
        &self,
        key: &str,
        w: S<toml::Value>,
        default: T,
        choose: impl Fn(&str, &toml::Value) -> Result<T, SceneError>,
    ) -> Result<[T; 6], SceneError> {
        let span = w.span();
        match w.get_ref() {
            toml::Value::Table(t) => {
                if let Some(bad) = t
                    .keys()
                    .find(|k| *k != "default" && !SIDES.contains(&k.as_str()))
                {
                    return Err(self.error(
                        span,
                        format!(
                            "`{key}` has no side `{bad}`; the sides are default, {}",
                            SIDES.join(", ")
                        ),
                    ));
                }
                let default = match t.get("default") {
                    Some(v) => choose(&format!("{key}.default"), v)?,
                    None => default,
                };
                let mut sides = [default; 6];
                for (value, side) in sides.iter_mut().zip(SIDES) {
                    if let Some(v) = t.get(side) {
                        *value = choose(&format!("{key}.{side}"), v)?;
                    }
                }
                Ok(sides)
            }
            v => Ok([choose(key, v)?; 6]),
        }
    }

    /// Checks that the box `(lo, hi)` of `label` lies inside the domain.
    pub(super) fn inside_domain(
        &self,
        label: &str,
        (lo, hi): (DVec3, DVec3),
        domain: &Domain,
        span: Range<usize>,
    ) -> Result<(), SceneError> {
        if lo.cmplt(domain.min).any() || hi.cmpgt(domain.max).any() {
            return Err(self.error(
                span,
                format!(
                    "{label} spans {} to {}, which is not inside the domain {} to {}",
                    Vector(lo),
                    Vector(hi),
                    Vector(domain.min),
                    Vector(domain.max)
                ),
            ));
        }
        Ok(())
    }

    fn body(
        &self,
        index: usize,
        b: BodyFile,
        span: Range<usize>,
        domain: &Domain,
    ) -> Result<Body, SceneError> {
        let shape_name = *b.shape.get_ref();
        let label = format!("body {index} ({})", shape_label(shape_name));
        let at = (label.as_str(), &span);
        let shape = match shape_name {
            ShapeName::Box => self.body_box(at, &b)?,
            ShapeName::Sphere | ShapeName::Cylinder => self.body_round(at, &b)?,
        };
        let velocity = match &b.velocity {
            Some(v) => self.vector("velocity", v)?,
            None => DVec3::ZERO,
        };
        self.inside_domain(&label, shape.bounds(), domain, span)?;
        Ok(Body { shape, velocity })
    }

    /// A box body: `min` and `max`, `max` above `min` on every axis.
    fn body_box(
        &self,
        (label, span): (&str, &Range<usize>),
        b: &BodyFile,
    ) -> Result<Shape, SceneError> {
        self.need((label, span), "min", b.min.is_some())?;
        self.need((label, span), "max", b.max.is_some())?;
        self.refuse(label, "center", b.center.as_ref().map(|v| v.span()))?;
        self.refuse(label, "radius", b.radius.as_ref().map(|v| v.span()))?;
        self.refuse(label, "axis", b.axis.as_ref().map(|v| v.span()))?;
        self.refuse(label, "length", b.length.as_ref().map(|v| v.span()))?;
        let max_span = b.max.as_ref().unwrap().span();
        let min = self.vector("min", b.min.as_ref().unwrap())?;
        let max = self.vector("max", b.max.as_ref().unwrap())?;
        if let Some(a) = (0..3).find(|&a| min[a] >= max[a]) {
            return Err(self.error(
                max_span,
                format!(
                    "{label}: `max` must exceed `min` on every axis, but on {} max = {} \
                     and min = {}",
                    ["x", "y", "z"][a],
                    max[a],
                    min[a]
                ),
            ));
        }
        Ok(Shape::AxisBox { min, max })
    }

    /// A sphere (`center`, `radius`) or a cylinder (also `axis` and
    /// `length`) body.
    fn body_round(
        &self,
        (label, span): (&str, &Range<usize>),
        b: &BodyFile,
    ) -> Result<Shape, SceneError> {
        self.need((label, span), "center", b.center.is_some())?;
        self.need((label, span), "radius", b.radius.is_some())?;
        self.refuse(label, "min", b.min.as_ref().map(|v| v.span()))?;
        self.refuse(label, "max", b.max.as_ref().map(|v| v.span()))?;
        let center = self.vector("center", b.center.as_ref().unwrap())?;
        let radius = self.positive("radius", b.radius.clone(), 0.0)?;
        if *b.shape.get_ref() == ShapeName::Sphere {
            self.refuse(label, "axis", b.axis.as_ref().map(|v| v.span()))?;
            self.refuse(label, "length", b.length.as_ref().map(|v| v.span()))?;
            return Ok(Shape::Sphere { center, radius });
        }
        self.need((label, span), "axis", b.axis.is_some())?;
        self.need((label, span), "length", b.length.is_some())?;
        let axis = match *b.axis.as_ref().unwrap().get_ref() {
            AxisName::X => DVec3::X,
            AxisName::Y => DVec3::Y,
            AxisName::Z => DVec3::Z,
        };
        let length = self.positive("length", b.length.clone(), 0.0)?;
        Ok(Shape::Cylinder {
            center,
            axis,
            radius,
            length,
        })
    }

    /// Refuses a `label` without its key `key`.
    fn need(
        &self,
        (label, span): (&str, &Range<usize>),
        key: &str,
        present: bool,
    ) -> Result<(), SceneError> {
        if present {
            Ok(())
        } else {
            Err(self.error(span.clone(), format!("{label} needs `{key}`")))
        }
    }

    /// Refuses the key `key`, written at `at`, which `label` does not take.
    fn refuse(&self, label: &str, key: &str, at: Option<Range<usize>>) -> Result<(), SceneError> {
        match at {
            Some(s) => Err(self.error(s, format!("{label} does not take `{key}`"))),
            None => Ok(()),
        }
    }
}

/// Ten times the speed of a fall from the top of the fluid (or of an emitter) to the domain's
/// floor (along gravity), plus the fastest initial or inflow velocity: density then varies by
/// about 1 % (Monaghan 1994, sec. 3).
fn default_sound_speed(
    gravity: DVec3,
    domain: &Domain,
    bodies: &[Body],
    emitters: &[Emitter],
) -> f64 {
    let down = gravity.normalize_or_zero();
    let floor = corners(domain.min, domain.max)
        .map(|c| c.dot(down))
        .into_iter()
        .fold(f64::MIN, f64::max);
    let top = bodies
        .iter()
        .flat_map(|b| {
            let (lo, hi) = b.shape.bounds();
            corners(lo, hi).map(|c| c.dot(down))
        })
        .chain(emitters.iter().map(|e| e.center.dot(down)))
        .fold(f64::MAX, f64::min);
    let fall = (floor - top).max(0.0);
    let v0 = bodies
        .iter()
        .map(|b| b.velocity.length())
        .chain(emitters.iter().map(|e| e.speed))
        .fold(0.0, f64::max);
    10.0 * (2.0 * gravity.length() * fall + v0 * v0).sqrt().max(1e-3)
}
