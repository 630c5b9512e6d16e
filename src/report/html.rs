//! `index.html` of a report: one self-contained page (inline CSS, no
//! scripts, no external assets) that shows the plots, the contact sheets
//! and the metrics table, and links the run's raw files. Every reference is
//! a relative path to a file in the run folder, so it opens offline.

use std::fmt::Write;

/// Escapes text for HTML element content and attribute values.
pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            _ => o.push(c),
        }
    }
    o
}

/// A figure of the page: an image file (relative to the report folder) and
/// a caption.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    pub src: String,
    pub caption: String,
}

/// One section: a heading, an optional note (e.g. why a plot is absent)
/// and its figures.
#[derive(Clone, Debug, PartialEq)]
pub struct Section {
    pub title: String,
    pub note: Option<String>,
    pub figures: Vec<Figure>,
}

/// What the page shows.
#[derive(Clone, Debug, PartialEq)]
pub struct Page {
    pub title: String,
    /// One-line facts under the title (dataset, method, frames, ...).
    pub facts: Vec<String>,
    /// (name, value) rows of the metrics table.
    pub metrics: Vec<(String, String)>,
    pub sections: Vec<Section>,
    /// (label, relative path) links to the run's raw files.
    pub links: Vec<(String, String)>,
}

const STYLE: &str = "body{font-family:sans-serif;margin:24px;max-width:1400px;color:#222}\
h1{font-size:1.6em;margin-bottom:4px}h2{font-size:1.25em;margin-top:32px;border-bottom:1px solid #ccc}\
.facts{color:#555}table{border-collapse:collapse;font-size:0.92em}\
td{padding:2px 14px 2px 4px;border-bottom:1px solid #eee}td.v{font-family:monospace;text-align:right}\
figure{margin:12px 0}figcaption{color:#555;font-size:0.9em}img{max-width:100%;border:1px solid #ddd}\
.note{color:#a60}";

/// The page as HTML text.
pub fn render(p: &Page) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<h1>{}</h1>\n",
        escape(&p.title),
        escape(&p.title)
    );
    for f in &p.facts {
        let _ = writeln!(s, "<div class=\"facts\">{}</div>", escape(f));
    }
    let _ = writeln!(s, "<h2>Metrics</h2>\n<table>");
    for (k, v) in &p.metrics {
        let _ = writeln!(
            s,
            "<tr><td>{}</td><td class=\"v\">{}</td></tr>",
            escape(k),
            escape(v)
        );
    }
    let _ = writeln!(s, "</table>");
    for sec in &p.sections {
        let _ = writeln!(s, "<h2>{}</h2>", escape(&sec.title));
        if let Some(n) = &sec.note {
            let _ = writeln!(s, "<p class=\"note\">{}</p>", escape(n));
        }
        for fig in &sec.figures {
            let _ = writeln!(
                s,
                "<figure><img src=\"{}\" alt=\"{}\"><figcaption>{}</figcaption></figure>",
                escape(&fig.src),
                escape(&fig.caption),
                escape(&fig.caption)
            );
        }
    }
    if !p.links.is_empty() {
        let _ = writeln!(s, "<h2>Run files</h2>\n<ul>");
        for (label, href) in &p.links {
            let _ = writeln!(
                s,
                "<li><a href=\"{}\">{}</a></li>",
                escape(href),
                escape(label)
            );
        }
        let _ = writeln!(s, "</ul>");
    }
    s + "</body>\n</html>\n"
}

/// Every `src="..."` and `href="..."` value of `html`, unescaped, in order.
pub fn references(html: &str) -> Vec<String> {
    let mut out = Vec::new();
    for attr in ["src=\"", "href=\""] {
        let mut rest = html;
        while let Some(i) = rest.find(attr) {
            rest = &rest[i + attr.len()..];
            let Some(j) = rest.find('"') else { break };
            out.push(
                rest[..j]
                    .replace("&quot;", "\"")
                    .replace("&#39;", "'")
                    .replace("&lt;", "<")
                    .replace("&gt;", ">")
                    .replace("&amp;", "&"),
            );
            rest = &rest[j..];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_and_lists_references() {
        let p = Page {
            title: "a <b> & \"c\"".into(),
            facts: vec!["x".into()],
            metrics: vec![("ATE [cm]".into(), "0.05".into())],
            sections: vec![Section {
                title: "T".into(),
                note: Some("n".into()),
                figures: vec![Figure {
                    src: "a&b.png".into(),
                    caption: "c".into(),
                }],
            }],
            links: vec![("log".into(), "../log.txt".into())],
        };
        let h = render(&p);
        assert!(
            h.contains("<h1>a &lt;b&gt; &amp; &quot;c&quot;</h1>"),
            "{h}"
        );
        assert!(h.contains("src=\"a&amp;b.png\""), "{h}");
        assert!(!h.contains("http"), "{h}");
        assert_eq!(references(&h), vec!["a&b.png", "../log.txt"]);
    }
}
