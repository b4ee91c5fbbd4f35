//! Small helpers over quick-xml's writer, shared by the KML and WPML exports.

use quick_xml::Writer;
use quick_xml::events::{BytesDecl, BytesText, Event};
use std::io;

pub(crate) type Xml = Writer<Vec<u8>>;

/// A writer with the XML declaration written, indenting by two spaces.
pub(crate) fn document() -> io::Result<Xml> {
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
    w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))?;
    Ok(w)
}

/// `<name>value</name>`, the value escaped.
pub(crate) fn text(w: &mut Xml, name: &str, value: &str) -> io::Result<()> {
    w.create_element(name)
        .write_text_content(BytesText::new(value))?;
    Ok(())
}

/// A number with at most `decimals` decimals, trailing zeros dropped ("2", "0.25").
pub(crate) fn num(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    };
    if s == "-0" { "0".into() } else { s }
}

#[cfg(test)]
pub(crate) mod read {
    //! Reading XML back in the tests: every element's path and text, failing on malformed input.
    use quick_xml::Reader;
    use quick_xml::events::Event;

    /// (path like "kml/Document/Placemark/name", text) for every text node, in order.
    pub fn texts(xml: &[u8]) -> Vec<(String, String)> {
        let mut r = Reader::from_reader(xml);
        r.config_mut().trim_text(true);
        let mut stack: Vec<String> = Vec::new();
        let mut out = Vec::new();
        let mut buf = Vec::new();
        loop {
            match r.read_event_into(&mut buf).expect("well-formed XML") {
                Event::Start(e) => stack.push(e.name().as_ref().to_string()),
                Event::End(e) => {
                    let name = e.name().as_ref().to_string();
                    assert_eq!(
                        stack.pop().as_deref(),
                        Some(name.as_str()),
                        "mismatched tag"
                    );
                }
                Event::Text(t) => {
                    let s = t.xml10_content().into_owned();
                    if !s.is_empty() {
                        out.push((stack.join("/"), s));
                    }
                }
                Event::Eof => break,
                _ => {}
            }
            buf.clear();
        }
        assert!(stack.is_empty(), "unclosed {stack:?}");
        out
    }
}
