//! Consumes the parsed scene table and the `--set KEY=VALUE` overrides and
//! produces the table with the overrides applied, keeping for every value
//! where it came from, so that errors point at the file line or the
//! override.

use std::borrow::Cow;
use std::ops::Range;

use toml::Spanned;
use toml::de::{DeTable, DeValue};

use crate::error::SceneError;

/// The text a scene was read from, and the overrides appended to it.
///
/// Override values get spans past the end of the file text, in a virtual
/// text `file \n value_1 \n value_2 ...`, so a span tells at once whether
/// a value came from the file or from which `--set`.
pub struct Source {
    /// The file name or built-in scene name.
    pub origin: String,
    text: String,
    file_len: usize,
    overrides: Vec<(Range<usize>, String)>,
}

impl Source {
    /// A source for `text` read from `origin`.
    pub fn new(origin: &str, text: &str) -> Self {
        Source {
            origin: origin.into(),
            text: text.into(),
            file_len: text.len(),
            overrides: Vec::new(),
        }
    }

    /// An error at `span` of the virtual text.
    pub fn error(&self, span: Range<usize>, message: String) -> SceneError {
        if span.start >= self.file_len
            && let Some((_, arg)) = self.overrides.iter().find(|(r, _)| r.contains(&span.start))
        {
            return SceneError {
                origin: format!("{} (--set {arg})", self.origin),
                location: None,
                message,
            };
        }
        SceneError {
            origin: self.origin.clone(),
            location: Some(self.line_col(span.start)),
            message,
        }
    }

    /// An error about the scene as a whole.
    pub fn general(&self, message: String) -> SceneError {
        SceneError {
            origin: self.origin.clone(),
            location: None,
            message,
        }
    }

    /// A TOML syntax or type error. With `table`, the key whose value the
    /// error points at is named: serde's messages ("unknown variant `cube`")
    /// do not say which key they are about.
    pub fn toml_error(&self, e: &toml::de::Error, table: Option<&DeTable<'_>>) -> SceneError {
        let message = e.message().trim().to_string();
        match e.span() {
            Some(span) => {
                let key = table.and_then(|t| key_at(t, &span, ""));
                match key {
                    Some(k) if !message.contains(&format!("`{k}`")) => {
                        self.error(span, format!("`{k}`: {message}"))
                    }
                    _ => self.error(span, message),
                }
            }
            None => self.general(message),
        }
    }

    fn line_col(&self, offset: usize) -> (usize, usize) {
        let before = &self.text[..offset.min(self.file_len)];
        let line = before.matches('\n').count() + 1;
        let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        (line, col)
    }

    /// Applies `KEY=VALUE` overrides to `table`.
    pub fn apply<'t>(
        &mut self,
        table: Spanned<DeTable<'t>>,
        overrides: &'t [String],
    ) -> Result<Spanned<DeTable<'t>>, SceneError> {
        let root_span = table.span();
        let mut root = DeValue::Table(table.into_inner());
        for arg in overrides {
            let bad = |message: String| SceneError {
                origin: format!("--set {arg}"),
                location: None,
                message,
            };
            let Some((key, value)) = arg.split_once('=') else {
                return Err(bad(
                    "an override must read KEY=VALUE, e.g. `--set h=0.025`".into()
                ));
            };
            let (key, value) = (key.trim(), value.trim());
            let start = self.text.len() + 1;
            self.text.push('\n');
            self.text.push_str(value);
            let span = start..start + value.len().max(1);
            self.overrides.push((span.clone(), arg.clone()));
            let parsed = match DeValue::parse(value) {
                Ok(v) => shifted(v, start),
                // A bare word such as `open` is taken as a string.
                Err(_) => Spanned::new(span.clone(), DeValue::String(Cow::Borrowed(value))),
            };
            let path: Vec<&str> = key.split('.').collect();
            if path.iter().any(|p| p.is_empty()) {
                return Err(bad(format!(
                    "`{key}` is not a key path such as `h`, `domain.max` or `body.0.radius`"
                )));
            }
            set(&mut root, &path, 0, parsed, &span).map_err(bad)?;
            if let (DeValue::Table(t), Some(other)) = (&mut root, replaced_key(key)) {
                t.remove(other);
            }
        }
        let DeValue::Table(table) = root else {
            unreachable!("the root stays a table")
        };
        Ok(Spanned::new(root_span, table))
    }
}

/// The cadence keys exclude each other: an override of one drops the other, whether the file
/// or an earlier override gave it, so the last one given wins.
fn replaced_key(key: &str) -> Option<&'static str> {
    match key {
        "steps_per_frame" => Some("frame_interval"),
        "frame_interval" => Some("steps_per_frame"),
        _ => None,
    }
}

/// The dotted path of the innermost key whose value spans `span`.
fn key_at(table: &DeTable<'_>, span: &Range<usize>, prefix: &str) -> Option<String> {
    table.iter().find_map(|(k, v)| {
        let path = if prefix.is_empty() {
            k.get_ref().to_string()
        } else {
            format!("{prefix}.{}", k.get_ref())
        };
        value_key_at(v, span, path)
    })
}

fn value_key_at(v: &Spanned<DeValue<'_>>, span: &Range<usize>, path: String) -> Option<String> {
    // Containers are searched whatever their own span (an array of tables
    // spans only its first header); a leaf must contain the error.
    let inner = match v.get_ref() {
        DeValue::Table(t) => key_at(t, span, &path),
        DeValue::Array(items) => items
            .iter()
            .enumerate()
            .find_map(|(i, item)| value_key_at(item, span, format!("{path}.{i}"))),
        _ => None,
    };
    let vs = v.span();
    inner.or_else(|| (span.start >= vs.start && span.end <= vs.end).then_some(path))
}

/// Sets `path[depth..]` below `node` to `value`, creating tables on the way;
/// a numeric part indexes an array (`body.0.radius`).
fn set<'t>(
    node: &mut DeValue<'t>,
    path: &[&'t str],
    depth: usize,
    value: Spanned<DeValue<'t>>,
    span: &Range<usize>,
) -> Result<(), String> {
    let part = path[depth];
    let here = || path[..depth].join(".");
    let child = match node {
        DeValue::Table(t) => t
            .entry(Spanned::new(span.clone(), Cow::Borrowed(part)))
            .or_insert_with(|| Spanned::new(span.clone(), DeValue::Table(DeTable::new()))),
        DeValue::Array(items) => {
            let n = items.len();
            let index: usize = part
                .parse()
                .map_err(|_| format!("`{}` is an array: `{part}` must be an index", here()))?;
            items.get_mut(index).ok_or_else(|| {
                format!(
                    "`{}` has {n} entries, so index {index} does not exist",
                    here()
                )
            })?
        }
        _ => {
            return Err(format!(
                "`{}` is not a table, so `{}` cannot be set",
                here(),
                path.join(".")
            ));
        }
    };
    if depth + 1 == path.len() {
        *child = value;
        Ok(())
    } else {
        set(child.get_mut(), path, depth + 1, value, span)
    }
}

/// Moves every span of `v` (parsed from an override string) by `offset`.
fn shifted(v: Spanned<DeValue<'_>>, offset: usize) -> Spanned<DeValue<'_>> {
    let span = v.span();
    let inner = match v.into_inner() {
        DeValue::Array(items) => {
            DeValue::Array(items.into_iter().map(|i| shifted(i, offset)).collect())
        }
        DeValue::Table(t) => {
            let mut out = DeTable::new();
            for (k, val) in t {
                let ks = k.span();
                out.insert(
                    Spanned::new(ks.start + offset..ks.end + offset, k.into_inner()),
                    shifted(val, offset),
                );
            }
            DeValue::Table(out)
        }
        other => other,
    };
    Spanned::new(span.start + offset..span.end + offset, inner)
}
