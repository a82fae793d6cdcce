//! Consumes XML attribute text and produces it escaped or parsed: the little XML that the
//! frame and series readers and writers need (attributes of one start tag, entities).

/// Escapes `&`, `<`, `>`, `"` and `'` for use inside a double-quoted XML attribute.
pub(crate) fn escape_attribute(s: &str) -> String {
    let mut escaped = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => escaped.push_str("&amp;"),
            '<' => escaped.push_str("&lt;"),
            '>' => escaped.push_str("&gt;"),
            '"' => escaped.push_str("&quot;"),
            '\'' => escaped.push_str("&apos;"),
            c => escaped.push(c),
        }
    }
    escaped
}

/// The attributes of an XML start tag and the text after it.
pub(crate) struct Tag<'a> {
    attributes: Vec<(String, String)>,
    /// The text after the tag's `>` or `/>`.
    pub(crate) after: &'a str,
    /// Whether the tag closed itself (`/>`).
    pub(crate) self_closing: bool,
}

impl Tag<'_> {
    /// The unescaped value of attribute `key`.
    pub(crate) fn get(&self, key: &str) -> Option<&str> {
        self.attributes
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }
}

/// Parses the `key="value"` pairs of a start tag whose name has already been consumed, up to
/// its `>` or `/>`.
pub(crate) fn parse_tag(s: &str) -> std::result::Result<Tag<'_>, String> {
    let mut attributes = Vec::new();
    let mut rest = s;
    loop {
        rest = rest.trim_start();
        for (end, self_closing) in [("/>", true), (">", false)] {
            if let Some(after) = rest.strip_prefix(end) {
                return Ok(Tag {
                    attributes,
                    after,
                    self_closing,
                });
            }
        }
        let eq = rest
            .find('=')
            .ok_or("malformed attribute: no `=` before the end of the tag")?;
        let key = rest[..eq].trim().to_string();
        let value = rest[eq + 1..].trim_start();
        let quote = value
            .chars()
            .next()
            .filter(|q| *q == '"' || *q == '\'')
            .ok_or_else(|| format!("attribute `{key}` is not quoted"))?;
        let close = value[1..]
            .find(quote)
            .ok_or_else(|| format!("attribute `{key}` is not closed"))?;
        attributes.push((key, unescape(&value[1..1 + close])));
        rest = &value[close + 2..];
    }
}

/// Undoes XML's predefined entities and numeric character references.
fn unescape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut rest = s;
    while let Some(at) = rest.find('&') {
        out.push_str(&rest[..at]);
        rest = &rest[at..];
        let entity = rest.find(';').map(|end| (&rest[1..end], end));
        let decoded = entity.and_then(|(name, end)| {
            let c = match name {
                "amp" => '&',
                "lt" => '<',
                "gt" => '>',
                "quot" => '"',
                "apos" => '\'',
                _ => {
                    let code = match name.strip_prefix("#x") {
                        Some(hex) => u32::from_str_radix(hex, 16).ok()?,
                        None => name.strip_prefix('#')?.parse().ok()?,
                    };
                    char::from_u32(code)?
                }
            };
            Some((c, end))
        });
        match decoded {
            Some((c, end)) => {
                out.push(c);
                rest = &rest[end + 1..];
            }
            None => {
                out.push('&');
                rest = &rest[1..];
            }
        }
    }
    out.push_str(rest);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xml_entities_are_unescaped() {
        assert_eq!(
            unescape("a&amp;b&lt;&gt;&quot;&apos;&#65;&#x42;&bogus;"),
            "a&b<>\"'AB&bogus;"
        );
        assert_eq!(unescape(&escape_attribute("<&\"'>")), "<&\"'>");
    }

    #[test]
    fn a_start_tag_gives_its_unescaped_attributes_and_the_rest() {
        let tag = parse_tag(r#" Name="a &amp; b" offset='12'/>tail"#).unwrap();
        assert_eq!(tag.get("Name"), Some("a & b"));
        assert_eq!(tag.get("offset"), Some("12"));
        assert!(tag.self_closing);
        assert_eq!(tag.after, "tail");
        assert!(parse_tag(" Name=unquoted>").is_err());
    }
}
