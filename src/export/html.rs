//! The pieces the HTML pages are made of (report.html of a tape, index.html of a batch): one
//! style sheet, escaping, tables, verdict cells, and the inline check that every image loaded
//! (`data-images` on `<html>`: `ok` or `broken N`, read by the browser test).
//! Must not: reference anything outside the page (no fonts, scripts or styles from elsewhere):
//! a page can be mailed or archived alone.

use std::fmt::Write;

use crate::export::qc::Verdict;

/// The pages' style sheet.
pub const CSS: &str = "\
:root{--pass:#1e7e34;--pass-bg:#e3f3e7;--warn:#8a5300;--warn-bg:#fff1d6;--fail:#a8001d;--fail-bg:#fde4e7}\n\
body{font-family:system-ui,-apple-system,'Segoe UI',Roboto,'DejaVu Sans',sans-serif;color:#222;max-width:1120px;margin:0 auto;padding:16px 24px 48px;line-height:1.4}\n\
h1{font-size:26px;margin:8px 0 4px}h2{font-size:20px;margin:32px 0 8px;border-bottom:2px solid #e4e4e4;padding-bottom:4px}h3{font-size:16px;margin:20px 0 6px}\n\
p.sub{color:#555;margin:0 0 12px}\n\
table{border-collapse:collapse;margin:6px 0 12px;font-size:14px;max-width:100%}\n\
th,td{padding:4px 10px;border-bottom:1px solid #e2e2e2;text-align:left;vertical-align:top}\n\
th{background:#f3f3f3;font-weight:600}tr:nth-child(even) td{background:#fbfbfb}\n\
td.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}\n\
td.hash,code{font-family:ui-monospace,'DejaVu Sans Mono',monospace;font-size:12px;word-break:break-all}\n\
.scroll{overflow-x:auto;max-width:100%}\n\
td.verdict{font-weight:700;text-transform:uppercase;font-size:12px;letter-spacing:.04em;white-space:nowrap;text-align:center}\n\
td.pass,span.pass{color:var(--pass);background:var(--pass-bg)!important}td.warning,span.warning{color:var(--warn);background:var(--warn-bg)!important}\n\
td.fail,span.fail{color:var(--fail);background:var(--fail-bg)!important}\n\
span.badge{display:inline-block;padding:2px 10px;border-radius:12px;font-weight:700;font-size:13px;margin-right:6px}\n\
.limit{color:#555;font-size:13px}.area{color:#555;font-size:13px;white-space:nowrap}\n\
ul.warnings li{color:var(--warn)}\n\
figure{margin:12px 0 20px}figure svg{width:100%;height:auto;display:block;border:1px solid #e4e4e4}figcaption{color:#555;font-size:13px;margin-top:4px}\n\
svg.thumb{display:block}\n\
nav a{margin-right:14px}\n\
";

/// The inline script that marks `<html data-images=…>` once the page has loaded: `ok` when
/// every `<img>` decoded (`complete` and a natural width), else `broken N`.
pub const IMAGE_CHECK: &str = "<script>addEventListener('load',function(){var b=0;for(var i of document.images){if(!(i.complete&&i.naturalWidth>0))b++;}document.documentElement.dataset.images=b?'broken '+b:'ok';});</script>\n";

/// The page's head and the opening of its body.
pub fn head(title: &str) -> String {
    format!(
        "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><meta name=\"viewport\" content=\"width=device-width,initial-scale=1\">\
         <title>{}</title>\n<style>\n{CSS}</style>\n{IMAGE_CHECK}</head><body>\n",
        esc(title)
    )
}

/// Text for HTML (element content and attribute values).
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// A cell: text (escaped), or a number (right-aligned), or a hash (monospace).
pub enum Cell {
    Text(String),
    Num(String),
    Hash(String),
    /// Markup as it is (already escaped by the caller).
    Raw(String),
    Verdict(Verdict),
}

impl Cell {
    pub fn text(s: impl AsRef<str>) -> Cell {
        Cell::Text(s.as_ref().to_string())
    }
    pub fn num(v: f64) -> Cell {
        Cell::Num(crate::export::qc::number(v))
    }
    pub fn int(v: impl std::fmt::Display) -> Cell {
        Cell::Num(v.to_string())
    }
    fn render(&self, out: &mut String) {
        let _ = match self {
            Cell::Text(s) => write!(out, "<td>{}</td>", esc(s)),
            Cell::Num(s) => write!(out, "<td class=\"num\">{}</td>", esc(s)),
            Cell::Hash(s) => write!(out, "<td class=\"hash\">{}</td>", esc(s)),
            Cell::Raw(s) => write!(out, "<td>{s}</td>"),
            Cell::Verdict(v) => write!(out, "<td class=\"verdict {0}\">{0}</td>", v.name()),
        };
    }
}

/// A table with a header row (none when `headers` is empty); `id` when given.
pub fn table(id: Option<&str>, headers: &[&str], rows: Vec<Vec<Cell>>) -> String {
    let mut out = String::from("<div class=\"scroll\"><table");
    if let Some(id) = id {
        let _ = write!(out, " id=\"{}\"", esc(id));
    }
    out.push('>');
    if !headers.is_empty() {
        out.push_str("<thead><tr>");
        for h in headers {
            let _ = write!(out, "<th>{}</th>", esc(h));
        }
        out.push_str("</tr></thead>");
    }
    out.push_str("<tbody>\n");
    for r in rows {
        out.push_str("<tr>");
        for c in &r {
            c.render(&mut out);
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</tbody></table></div>\n");
    out
}

/// A two-column table of names and values.
pub fn pairs(rows: Vec<(&str, Cell)>) -> String {
    table(None, &[], rows.into_iter().map(|(k, v)| vec![Cell::text(k), v]).collect())
}

/// A badge of a verdict count, e.g. `3 pass`.
pub fn badge(v: Verdict, n: usize) -> String {
    format!("<span class=\"badge {0}\">{n} {0}</span>", v.name())
}
