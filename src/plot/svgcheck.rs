//! A small XML well-formedness check for the tests: tags balance, attributes are quoted, entities
//! are known; returns the elements with their attributes and text for structural assertions.

#[derive(Debug, Clone)]
pub struct Element {
    pub name: String,
    pub attrs: Vec<(String, String)>,
    /// Text directly inside the element, entities decoded, trimmed.
    pub text: String,
}

impl Element {
    pub fn attr(&self, key: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }
}

fn decode(s: &str) -> Result<String, String> {
    let mut out = String::new();
    let mut rest = s;
    while let Some(i) = rest.find('&') {
        out.push_str(&rest[..i]);
        let end = rest[i..].find(';').ok_or("unterminated entity")? + i;
        let ent = &rest[i + 1..end];
        out.push(match ent {
            "lt" => '<',
            "gt" => '>',
            "amp" => '&',
            "quot" => '"',
            "apos" => '\'',
            _ => return Err(format!("unknown entity &{ent};")),
        });
        rest = &rest[end + 1..];
    }
    out.push_str(rest);
    Ok(out)
}

fn is_name(s: &str) -> bool {
    !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | ':' | '.'))
}

/// Parses `doc`; Err says where it is not well-formed.
pub fn parse(doc: &str) -> Result<Vec<Element>, String> {
    let mut elems: Vec<Element> = Vec::new();
    let mut stack: Vec<(String, usize)> = Vec::new();
    let mut pos = 0;
    let mut roots = 0;
    while pos < doc.len() {
        let rest = &doc[pos..];
        let Some(lt) = rest.find('<') else {
            if !rest.trim().is_empty() && stack.is_empty() {
                return Err("text after the root element".into());
            }
            if let Some((_, idx)) = stack.last() {
                elems[*idx].text.push_str(&decode(rest)?);
            }
            break;
        };
        let text = &rest[..lt];
        if text.contains('>') {
            return Err(format!("stray '>' at {pos}"));
        }
        if !text.trim().is_empty() {
            match stack.last() {
                Some((_, idx)) => elems[*idx].text.push_str(decode(text)?.trim()),
                None => return Err(format!("text outside the root at {pos}")),
            }
        }
        pos += lt;
        let rest = &doc[pos..];
        if rest.starts_with("<?") {
            pos += rest.find("?>").ok_or("unterminated <?")? + 2;
            continue;
        }
        if rest.starts_with("<!--") {
            pos += rest.find("-->").ok_or("unterminated comment")? + 3;
            continue;
        }
        let gt = rest
            .find('>')
            .ok_or_else(|| format!("unterminated tag at {pos}"))?;
        let tag = &rest[1..gt];
        pos += gt + 1;
        if let Some(name) = tag.strip_prefix('/') {
            let name = name.trim();
            match stack.pop() {
                Some((open, _)) if open == name => {}
                Some((open, _)) => return Err(format!("</{name}> closes <{open}>")),
                None => return Err(format!("</{name}> without an open tag")),
            }
            continue;
        }
        let (body, self_closing) = match tag.strip_suffix('/') {
            Some(b) => (b, true),
            None => (tag, false),
        };
        let name_end = body.find(char::is_whitespace).unwrap_or(body.len());
        let name = &body[..name_end];
        if !is_name(name) {
            return Err(format!("bad tag name {name:?}"));
        }
        let mut attrs = Vec::new();
        let mut a = body[name_end..].trim_start();
        while !a.is_empty() {
            let eq = a
                .find('=')
                .ok_or_else(|| format!("attribute without value in <{name}>"))?;
            let key = a[..eq].trim();
            if !is_name(key) {
                return Err(format!("bad attribute name {key:?} in <{name}>"));
            }
            let v = a[eq + 1..].trim_start();
            let q = v.chars().next().ok_or("missing attribute value")?;
            if q != '"' && q != '\'' {
                return Err(format!("unquoted attribute {key} in <{name}>"));
            }
            let close = v[1..].find(q).ok_or("unterminated attribute value")? + 1;
            let raw = &v[1..close];
            if raw.contains('<') {
                return Err(format!("'<' in attribute {key}"));
            }
            if attrs.iter().any(|(k, _): &(String, String)| k == key) {
                return Err(format!("duplicate attribute {key} in <{name}>"));
            }
            attrs.push((key.to_string(), decode(raw)?));
            a = v[close + 1..].trim_start();
        }
        if stack.is_empty() {
            roots += 1;
            if roots > 1 {
                return Err("more than one root element".into());
            }
        }
        elems.push(Element {
            name: name.to_string(),
            attrs,
            text: String::new(),
        });
        if !self_closing {
            stack.push((name.to_string(), elems.len() - 1));
        }
    }
    if let Some((open, _)) = stack.last() {
        return Err(format!("<{open}> never closed"));
    }
    if roots != 1 {
        return Err("no root element".into());
    }
    Ok(elems)
}

/// (font size in px, text) of every `<text>` with text in it; Err names a text without a size.
/// plotters writes `font-size` as an attribute in px; a `style` or a unit would need more care,
/// so anything but a plain number is refused rather than guessed.
pub fn font_sizes(elems: &[Element]) -> Result<Vec<(f64, String)>, String> {
    let mut out = Vec::new();
    for e in elems
        .iter()
        .filter(|e| e.name == "text" && !e.text.is_empty())
    {
        let raw = e
            .attr("font-size")
            .ok_or_else(|| format!("<text> {:?} has no font-size", e.text))?;
        let px: f64 = raw
            .trim()
            .strip_suffix("px")
            .unwrap_or(raw.trim())
            .parse()
            .map_err(|_| format!("<text> {:?} has font-size {raw:?}", e.text))?;
        out.push((px, e.text.clone()));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::{font_sizes, parse};

    #[test]
    fn font_sizes_are_read_or_refused() {
        let e = parse(
            r#"<svg><text font-size="14.5">a</text><text font-size="12px">b</text><text/></svg>"#,
        )
        .unwrap();
        assert_eq!(
            font_sizes(&e).unwrap(),
            vec![(14.5, "a".into()), (12.0, "b".into())]
        );
        let bad = parse(r#"<svg><text font-size="1em">a</text></svg>"#).unwrap();
        assert!(font_sizes(&bad).is_err());
        let none = parse(r#"<svg><text>a</text></svg>"#).unwrap();
        assert!(font_sizes(&none).is_err());
    }

    #[test]
    fn accepts_good_and_rejects_bad() {
        let ok = parse(r#"<svg a="1"><text x='2'>a &amp; b</text><line/></svg>"#).unwrap();
        assert_eq!(ok.len(), 3);
        assert_eq!(ok[1].text, "a & b");
        for bad in [
            "<svg><text></svg>",
            "<svg></svg><svg></svg>",
            "<svg a=1></svg>",
            "<svg><g></h></svg>",
            "<svg>&nope;</svg>",
            "<svg a=\"1\" a=\"2\"/>",
        ] {
            assert!(parse(bad).is_err(), "{bad}");
        }
    }
}
