//! Consumes the `[[probe]]` and `[[gauge]]` entries and the
//! `probe_interval` of a scene file's mirror and produces the validated
//! [`Probes`]: every entry named (letters, digits, `_`, `-`, `.`; no two
//! columns of the probes file alike), placed inside the domain, each filter
//! a window of zero or more seconds, the interval a positive time, gauges
//! only under a gravity that gives them a direction. [`crate::probes`]
//! reads them during a run.

use std::ops::Range;

use glam::DVec3;

use super::file::{GaugeFile, ProbeFile};
use super::validate::Validator;
use super::{S, Vector};
use crate::error::SceneError;
use crate::geometry::Domain;

/// The suffix of a filtered probe's column in the probes file.
pub const FILTERED_SUFFIX: &str = "_filtered";

/// A pressure probe (`[[probe]]`): a point where the run records the
/// fluid's pressure.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Probe {
    /// The column's name in `NAME_probes.csv` (letters, digits, `_`, `-`,
    /// `.`; unique among the file's columns).
    pub name: String,
    /// Where the sensor is (m), inside the domain.
    pub position: DVec3,
    /// The moving average's window (s); 0 for the raw reading alone.
    pub filter: f64,
}

/// A height gauge (`[[gauge]]`): a line along `-gravity` from its foot,
/// where the run records the height of the free surface above the foot.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Gauge {
    /// The column's name in `NAME_probes.csv`.
    pub name: String,
    /// The foot of the line (m), inside the domain.
    pub position: DVec3,
}

/// A scene's probes and gauges, and when they are read.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Probes {
    /// The pressure probes, in file order (the file's column order).
    pub probes: Vec<Probe>,
    /// The height gauges, in file order.
    pub gauges: Vec<Gauge>,
    /// `probe_interval` (s): a reading at the end of the first step at or
    /// past each multiple of it; `None` reads after every step.
    pub interval: Option<f64>,
}

impl Probes {
    /// True for a scene without probes or gauges: its run writes no probes
    /// file.
    pub fn is_empty(&self) -> bool {
        self.probes.is_empty() && self.gauges.is_empty()
    }

    /// Whether a step from time `before` to `after` (s) ends with a
    /// reading: always without an interval, else when the step reached a
    /// multiple `k interval` (`k >= 1`) that `before` had not. The rule
    /// depends on the two times alone, so a resumed run reads when the
    /// uninterrupted one did; steps are never shortened to land on a
    /// multiple (that would change the run).
    pub fn due(&self, before: f64, after: f64) -> bool {
        match self.interval {
            None => true,
            Some(interval) => {
                multiples_reached(after, interval) > multiples_reached(before, interval)
            }
        }
    }

    /// The probes that keep a moving average, in column order.
    pub fn filtered(&self) -> impl Iterator<Item = &Probe> {
        self.probes.iter().filter(|p| p.filter > 0.0)
    }
}

/// How many multiples `k interval` with `k >= 1` are at most `t`, as the
/// products `k * interval` round in `f64` (so a step that ends exactly on
/// `0.15 = 150 * 0.001` counts it, though `0.15 / 0.001` rounds below 150).
fn multiples_reached(t: f64, interval: f64) -> u64 {
    if t.is_nan() || t < interval {
        return 0;
    }
    let mut k = (t / interval).floor() as u64;
    while k > 0 && k as f64 * interval > t {
        k -= 1;
    }
    while (k + 1) as f64 * interval <= t {
        k += 1;
    }
    k
}

/// Where a probes-file column came from, for a clash's message.
struct Column {
    name: String,
    owner: String,
}

impl Validator<'_> {
    /// Validates the `[[probe]]` and `[[gauge]]` entries and
    /// `probe_interval` against `domain` and `gravity`.
    pub(super) fn probes(
        &self,
        (probe_files, gauge_files): (Vec<S<ProbeFile>>, Vec<S<GaugeFile>>),
        interval: Option<S<f64>>,
        domain: &Domain,
        gravity: DVec3,
    ) -> Result<Probes, SceneError> {
        let mut columns = vec![Column {
            name: "time".into(),
            owner: "the time column".into(),
        }];
        let mut probes = Vec::new();
        for (i, f) in probe_files.into_iter().enumerate() {
            let span = f.span();
            let f = f.into_inner();
            let label = format!("probe {i}");
            let name = self.column_name(&label, f.name, &span, &mut columns)?;
            let label = format!("{label} (`{name}`)");
            let position = self.probe_position(&label, &f.position, &span, domain)?;
            let filter = self
                .in_closed("filter", f.filter.clone(), 0.0, 0.0, f64::MAX)
                .map_err(|mut e| {
                    e.message = format!("{label}: {}", e.message);
                    e
                })?;
            if filter > 0.0 {
                let filtered = S::new(span.clone(), format!("{name}{FILTERED_SUFFIX}"));
                let owner = format!("{label}'s filtered column");
                self.claim(filtered, owner, &mut columns)?;
            }
            probes.push(Probe {
                name,
                position,
                filter,
            });
        }
        let mut gauges = Vec::new();
        for (i, f) in gauge_files.into_iter().enumerate() {
            let span = f.span();
            let f = f.into_inner();
            let label = format!("gauge {i}");
            if gravity == DVec3::ZERO {
                return Err(self.error(
                    span,
                    format!(
                        "{label} measures heights along `-gravity`, but `gravity` is [0, 0, 0]: \
                         give the scene a gravity or remove the gauge"
                    ),
                ));
            }
            let name = self.column_name(&label, f.name, &span, &mut columns)?;
            let label = format!("{label} (`{name}`)");
            let position = self.probe_position(&label, &f.position, &span, domain)?;
            gauges.push(Gauge { name, position });
        }
        let interval = match interval {
            None => None,
            Some(v) if probes.is_empty() && gauges.is_empty() => {
                return Err(self.error(
                    v.span(),
                    "`probe_interval` is the sampling interval of `[[probe]]` and `[[gauge]]` \
                     entries, but the scene has none"
                        .into(),
                ));
            }
            some => Some(self.positive("probe_interval", some, 0.0)?),
        };
        Ok(Probes {
            probes,
            gauges,
            interval,
        })
    }

    /// An entry's `name`: present, CSV-safe, and no column's yet.
    fn column_name(
        &self,
        label: &str,
        name: Option<S<String>>,
        span: &Range<usize>,
        columns: &mut Vec<Column>,
    ) -> Result<String, SceneError> {
        let Some(name) = name else {
            return Err(self.error(
                span.clone(),
                format!("{label} needs `name`, its column in the probes file"),
            ));
        };
        let s = name.get_ref();
        let safe = |c: char| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.');
        if s.is_empty() || !s.chars().all(safe) {
            return Err(self.error(
                name.span(),
                format!(
                    "{label}: `name` must be letters, digits, `_`, `-` or `.` (it heads a CSV \
                     column), got {s:?}"
                ),
            ));
        }
        let owned = s.clone();
        self.claim(name, label.to_string(), columns)?;
        Ok(owned)
    }

    /// Adds the column `name` of `owner`, refusing one that is taken.
    fn claim(
        &self,
        name: S<String>,
        owner: String,
        columns: &mut Vec<Column>,
    ) -> Result<(), SceneError> {
        if let Some(c) = columns.iter().find(|c| c.name == *name.get_ref()) {
            return Err(self.error(
                name.span(),
                format!(
                    "{owner}: the probes file's columns must have distinct names, but `{}` is \
                     already {}'s",
                    c.name, c.owner
                ),
            ));
        }
        columns.push(Column {
            name: name.into_inner(),
            owner,
        });
        Ok(())
    }

    /// An entry's `position`: present, finite and inside the domain (its
    /// boundary included: a sensor may sit on a wall).
    fn probe_position(
        &self,
        label: &str,
        position: &Option<S<[f64; 3]>>,
        span: &Range<usize>,
        domain: &Domain,
    ) -> Result<DVec3, SceneError> {
        let Some(p) = position else {
            return Err(self.error(span.clone(), format!("{label} needs `position`")));
        };
        let x = self.vector("position", p)?;
        if x.cmplt(domain.min).any() || x.cmpgt(domain.max).any() {
            return Err(self.error(
                p.span(),
                format!(
                    "{label}: `position` must lie inside the domain {} to {}, got {}",
                    Vector(domain.min),
                    Vector(domain.max),
                    Vector(x)
                ),
            ));
        }
        Ok(x)
    }
}
