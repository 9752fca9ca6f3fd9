//! `replay.html`: one self-contained page (`page/replay.html`,
//! `page/replay.css`, `page/replay.js`, and the runs as JSON).
//!
//! Nothing is fetched: the page's Content-Security-Policy
//! ([`content_security_policy`]) is `default-src 'none'` with the page's own
//! script and style allowed by their SHA-256 hashes, so the browser refuses
//! any request the page (or anything injected into it) might make —
//! `fetch`, images, fonts, frames, form posts. The data sits in a
//! `<script type="application/json">` block, which is never executed; its
//! `<`, `>` and `&` are written as JSON escapes so no run name can end the
//! block.

use crate::replay::RunReplay;
use serde::Serialize;
use sha2::{Digest, Sha256};

const TEMPLATE: &str = include_str!("page/replay.html");
const CSS: &str = include_str!("page/replay.css");
const JS: &str = include_str!("page/replay.js");

/// Format tag of the page's data.
pub const FORMAT: &str = "swarm-replay/1";

#[derive(Serialize)]
struct PageData<'a> {
    format: &'a str,
    title: &'a str,
    runs: &'a [RunReplay],
}

/// `'sha256-…'` of a script or style element's text.
fn csp_hash(text: &str) -> String {
    format!(
        "'sha256-{}'",
        crate::replay::base64(&Sha256::digest(text.as_bytes()))
    )
}

/// The page's policy: nothing may be loaded or sent; only the page's own
/// script and style run.
pub fn content_security_policy() -> String {
    format!(
        "default-src 'none'; script-src {}; style-src {}; img-src 'none'; \
         connect-src 'none'; base-uri 'none'; form-action 'none'",
        csp_hash(JS),
        csp_hash(CSS)
    )
}

/// Escape text for HTML content and attribute values.
fn html_escape(s: &str) -> String {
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

/// JSON that can sit inside a `<script>` element: `<`, `>`, `&` escaped
/// (they only occur inside JSON strings, where `\u003c` means the same).
fn script_safe_json<T: Serialize>(v: &T) -> String {
    let s = serde_json::to_string(v).expect("serialising plain data cannot fail");
    s.replace('<', "\\u003c")
        .replace('>', "\\u003e")
        .replace('&', "\\u0026")
}

/// The page showing `runs` (one, or an experiment's, with a picker).
pub fn replay_html(title: &str, runs: &[RunReplay]) -> String {
    let data = script_safe_json(&PageData {
        format: FORMAT,
        title,
        runs,
    });
    let title = html_escape(title);
    let csp = content_security_policy();
    let values = [
        ("CSP", csp.as_str()),
        ("VERSION", env!("CARGO_PKG_VERSION")),
        ("TITLE", title.as_str()),
        ("CSS", CSS),
        ("DATA", data.as_str()),
        ("JS", JS),
    ];
    // Substitute the template's @NAME@ markers in one pass over the template
    // (never over substituted text).
    let mut out = String::with_capacity(TEMPLATE.len() + data.len() + JS.len() + CSS.len());
    let mut rest = TEMPLATE;
    while let Some(a) = rest.find('@') {
        out.push_str(&rest[..a]);
        let after = &rest[a + 1..];
        match after.find('@').and_then(|b| {
            let key = &after[..b];
            values.iter().find(|(k, _)| *k == key).map(|(_, v)| (b, *v))
        }) {
            Some((b, v)) => {
                out.push_str(v);
                rest = &after[b + 1..];
            }
            None => {
                out.push('@');
                rest = after;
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
    fn sha256_of_known_text() {
        // FIPS 180-2 example "abc".
        assert_eq!(
            csp_hash("abc"),
            "'sha256-ungWv48Bz+pBQUDeXa4iI7ADYaOWF3qctBD/YfIAFa0='"
        );
    }

    #[test]
    fn page_allows_only_its_own_script_and_style() {
        let html = replay_html("t <x> & \"y\"", &[]);
        let csp = content_security_policy();
        assert!(html.contains(&format!("content=\"{csp}\"")));
        assert!(csp.starts_with("default-src 'none';"));
        assert!(csp.contains("connect-src 'none'"));
        // The hashes are those of the texts actually in the page.
        let script = html
            .rsplit_once("<script>")
            .and_then(|(_, s)| s.split_once("</script>"))
            .map(|(s, _)| s)
            .unwrap();
        assert_eq!(script, JS);
        assert!(csp.contains(&csp_hash(script)));
        let style = html
            .split_once("<style>")
            .and_then(|(_, s)| s.split_once("</style>"))
            .map(|(s, _)| s)
            .unwrap();
        assert!(csp.contains(&csp_hash(style)));
        assert!(html.contains("<title>t &lt;x&gt; &amp; &quot;y&quot;</title>"));
        assert!(!html.contains("@JS@") && !html.contains("@DATA@"));
    }

    #[test]
    fn data_cannot_close_its_script_block() {
        let s = script_safe_json(
            &serde_json::json!({"name": "</script><script>alert(1)</script>@JS@"}),
        );
        assert!(!s.contains('<') && !s.contains('>'));
        let back: serde_json::Value = serde_json::from_str(&s).unwrap();
        assert_eq!(back["name"], "</script><script>alert(1)</script>@JS@");
        // A marker inside the data is not substituted.
        let html = replay_html("@JS@", &[]);
        assert_eq!(html.matches("'use strict'").count(), 1);
    }
}
