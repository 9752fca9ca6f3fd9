//! The documentation's relative links resolve: every `[text](path)`,
//! `[text](path#anchor)`, `[text](#anchor)` and `<img src="path">` in the
//! README, the CHANGELOG, `docs/`, `configs/` and `results/` names a file of
//! the repository, and an anchor names a heading of the Markdown file it
//! points into (GitHub's heading slugs). External links (`http:`, `https:`,
//! `mailto:`) are not fetched. Code spans and fenced blocks are skipped.
//!
//! Also: `docs/message-contract.md` agrees with the layout tables of the
//! `swarm-ipc` crate docs, and `swarm sim --help` lists the allowed values
//! of its enumerated flags.

use std::collections::BTreeSet;
use std::fs;
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("launch/ has a parent")
        .to_path_buf()
}

/// The Markdown files checked, relative to the repository root.
fn markdown_files(root: &Path) -> Vec<PathBuf> {
    let mut out = vec![root.join("README.md"), root.join("CHANGELOG.md")];
    for dir in ["docs", "configs", "results"] {
        collect(&root.join(dir), &mut out);
    }
    out.sort();
    out
}

fn collect(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            collect(&p, out);
        } else if p.extension().is_some_and(|x| x == "md") {
            out.push(p);
        }
    }
}

/// The text outside fenced code blocks and inline code spans, line by line
/// (so that reported line numbers are the file's).
fn prose_lines(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut fence: Option<&str> = None;
    for (i, line) in text.lines().enumerate() {
        let t = line.trim_start();
        let marker = if t.starts_with("```") {
            Some("```")
        } else if t.starts_with("~~~") {
            Some("~~~")
        } else {
            None
        };
        match (fence, marker) {
            (None, Some(m)) => {
                fence = Some(m);
                continue;
            }
            (Some(f), Some(m)) if f == m => {
                fence = None;
                continue;
            }
            (Some(_), _) => continue,
            (None, None) => {}
        }
        // Drop inline code spans (`...`).
        let mut kept = String::new();
        let mut in_code = false;
        for c in line.chars() {
            if c == '`' {
                in_code = !in_code;
            } else if !in_code {
                kept.push(c);
            }
        }
        out.push((i + 1, kept));
    }
    out
}

/// Link targets of one line: `](target)` and `src="target"`.
fn targets(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = line;
    while let Some(k) = rest.find("](") {
        let after = &rest[k + 2..];
        // A target ends at the first ')' or at a space (before a title).
        let end = after.find([')', ' ']).unwrap_or(after.len());
        out.push(after[..end].trim_matches(['<', '>']).to_string());
        rest = &after[end..];
    }
    let mut rest = line;
    while let Some(k) = rest.find("src=\"") {
        let after = &rest[k + 5..];
        let end = after.find('"').unwrap_or(after.len());
        out.push(after[..end].to_string());
        rest = &after[end..];
    }
    out
}

/// GitHub's anchor of a heading: lower case, punctuation other than `-` and
/// `_` dropped, spaces to `-`.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| {
            if c == ' ' {
                Some('-')
            } else if c.is_alphanumeric() || c == '-' || c == '_' {
                Some(c)
            } else {
                None
            }
        })
        .collect()
}

/// The anchors of a Markdown file's headings (repeated headings get `-1`,
/// `-2`, … as on GitHub).
fn anchors(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let mut fence = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fence = !fence;
            continue;
        }
        if fence {
            continue;
        }
        let t = line.trim_start();
        if t.starts_with('#') {
            let h = t.trim_start_matches('#');
            if h.starts_with(' ') {
                let heading: String = h.chars().filter(|&c| c != '`').collect();
                let base = slug(&heading);
                let mut s = base.clone();
                let mut k = 1;
                while out.contains(&s) {
                    s = format!("{base}-{k}");
                    k += 1;
                }
                out.insert(s);
            }
        }
        // Explicit anchors: <a name="x"> / id="x".
        for key in ["name=\"", "id=\""] {
            if let Some(k) = line.find(key) {
                let after = &line[k + key.len()..];
                if let Some(end) = after.find('"') {
                    out.insert(after[..end].to_string());
                }
            }
        }
    }
    out
}

/// Every broken relative link of `file`, as `file:line: target (why)`.
fn broken_links(root: &Path, file: &Path) -> Vec<String> {
    let text = fs::read_to_string(file).expect("a Markdown file of the repository is readable");
    let rel = file
        .strip_prefix(root)
        .unwrap_or(file)
        .display()
        .to_string();
    let dir = file.parent().unwrap_or(root);
    let mut bad = Vec::new();
    for (lineno, line) in prose_lines(&text) {
        for t in targets(&line) {
            if t.is_empty()
                || t.starts_with("http://")
                || t.starts_with("https://")
                || t.starts_with("mailto:")
            {
                continue;
            }
            let (path, anchor) = match t.split_once('#') {
                Some((p, a)) => (p, Some(a)),
                None => (t.as_str(), None),
            };
            let target = if path.is_empty() {
                file.to_path_buf()
            } else {
                dir.join(path)
            };
            if !target.exists() {
                bad.push(format!("{rel}:{lineno}: {t} (no such file)"));
                continue;
            }
            if let Some(a) = anchor {
                if target.extension().is_some_and(|x| x == "md") {
                    let body = fs::read_to_string(&target).unwrap_or_default();
                    if !anchors(&body).contains(a) {
                        bad.push(format!("{rel}:{lineno}: {t} (no heading #{a})"));
                    }
                }
            }
        }
    }
    bad
}

#[test]
fn every_relative_link_in_the_docs_resolves() {
    let root = repo();
    let files = markdown_files(&root);
    assert!(
        files.iter().any(|f| f.ends_with("docs/decisions.md")),
        "the docs were not found under {}",
        root.display()
    );
    let bad: Vec<String> = files.iter().flat_map(|f| broken_links(&root, f)).collect();
    assert!(bad.is_empty(), "broken links:\n{}", bad.join("\n"));
}

#[test]
fn the_checker_sees_a_broken_link_and_a_broken_anchor() {
    let dir = std::env::temp_dir().join(format!("swarm-docs-links-{}", std::process::id()));
    fs::create_dir_all(&dir).expect("temp dir");
    let f = dir.join("a.md");
    fs::write(
        &f,
        "# Top `code` heading\n\n## Run it (twice)\n\n\
         [ok](a.md) [ok](#top-code-heading) [ok](a.md#run-it-twice)\n\
         [gone](missing.md) [no anchor](#nowhere)\n\
         `[in code](missing2.md)`\n```\n[fenced](missing3.md)\n```\n\
         <img src=\"missing4.png\">\n",
    )
    .expect("write");
    let bad = broken_links(&dir, &f);
    fs::remove_dir_all(&dir).ok();
    assert_eq!(
        bad,
        [
            "a.md:6: missing.md (no such file)",
            "a.md:6: #nowhere (no heading #nowhere)",
            "a.md:11: missing4.png (no such file)",
        ],
    );
}

/// The help text of `swarm sim` from the flag `flag` to the next flag, with
/// white space folded (clap may wrap a long list of values).
fn help_of(help: &str, flag: &str) -> String {
    let mut out = Vec::new();
    let mut inside = false;
    for line in help.lines() {
        let t = line.trim_start();
        let starts_flag = t.starts_with('-');
        if starts_flag {
            inside = t.split([' ', ',', '=']).any(|w| w == flag);
        }
        if inside {
            out.push(t);
        }
    }
    out.join(" ")
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

#[test]
fn sim_help_lists_the_values_of_every_enumerated_flag() {
    use swarm_config::{Policy, SolverKind, Strategy};
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_swarm"))
        .args(["sim", "--help"])
        .output()
        .expect("the swarm binary runs");
    assert!(out.status.success(), "swarm sim --help failed: {out:?}");
    let help = String::from_utf8_lossy(&out.stdout);
    let names = |all: &[&str]| format!("[possible values: {}]", all.join(", "));
    let flags = [
        (
            "--strategy",
            names(&Strategy::ALL.iter().map(|v| v.as_str()).collect::<Vec<_>>()),
        ),
        (
            "--policy",
            names(&Policy::ALL.iter().map(|v| v.as_str()).collect::<Vec<_>>()),
        ),
        (
            "--solver",
            names(
                &SolverKind::ALL
                    .iter()
                    .map(|v| v.as_str())
                    .collect::<Vec<_>>(),
            ),
        ),
    ];
    for (flag, want) in flags {
        let text = help_of(&help, flag);
        assert!(
            text.contains(&want),
            "{flag}: {want} not in {text:?}\n{help}"
        );
    }
}

#[test]
fn run_help_lists_the_values_of_clock_and_agent_scheduling() {
    use swarm_config::Clock;
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_swarm"))
        .args(["run", "-h"])
        .output()
        .expect("the swarm binary runs");
    assert!(out.status.success(), "swarm run -h failed: {out:?}");
    let help = String::from_utf8_lossy(&out.stdout);
    let clocks: Vec<&str> = Clock::ALL.iter().map(|v| v.as_str()).collect();
    for (flag, want) in [
        (
            "--clock",
            format!("[possible values: {}]", clocks.join(", ")),
        ),
        (
            "--agent-scheduling",
            "[possible values: batch, normal, fifo]".to_string(),
        ),
    ] {
        let text = help_of(&help, flag);
        assert!(text.contains(&want), "{flag}: {want} not in {text:?}");
    }
}

/// The cells of a Markdown table row, trimmed.
fn cells(row: &str) -> Vec<String> {
    row.trim()
        .trim_matches('|')
        .split('|')
        .map(|c| c.trim().to_string())
        .collect()
}

/// `docs/message-contract.md` restates the layout tables of the `swarm-ipc`
/// crate documentation (which a unit test there checks against
/// `offset_of!`); the two must not drift: same types and sizes, same fields
/// with the same Rust types and offsets, same services and payload types.
#[test]
fn the_message_contract_page_matches_the_ipc_crate_tables() {
    let root = repo();
    let read = |p: &str| fs::read_to_string(root.join(p)).unwrap_or_else(|e| panic!("{p}: {e}"));
    let page = read("docs/message-contract.md");
    let lib = read("crates/ipc/src/lib.rs");
    let crate_rows: Vec<Vec<String>> = lib
        .lines()
        .filter_map(|l| l.strip_prefix("//! "))
        .filter(|l| l.starts_with("| `"))
        .map(cells)
        .collect();
    // Fields: | type | field | Rust type | offset | size | meaning |
    let crate_fields: Vec<[String; 4]> = crate_rows
        .iter()
        .filter(|c| c.len() == 6)
        .map(|c| [c[0].clone(), c[1].clone(), c[2].clone(), c[3].clone()])
        .collect();
    // Sizes: | type | iceoryx2 type name | size | align |
    let crate_sizes: Vec<(String, String)> = crate_rows
        .iter()
        .filter(|c| c.len() == 4)
        .map(|c| (c[0].clone(), format!("({}, {})", c[2], c[3])))
        .collect();
    // Services: | service | pattern | payload type name | writer | readers |
    let crate_services: Vec<(String, String)> = crate_rows
        .iter()
        .filter(|c| c.len() == 5 && c[0].starts_with("`swarm/"))
        .map(|c| (c[0].clone(), c[2].clone()))
        .collect();

    // The page: | type (size, align) | field | type | offset | meaning |,
    // the type cell empty on a type's later rows.
    let mut ty = String::new();
    let mut page_fields = Vec::new();
    let mut page_sizes = Vec::new();
    let mut page_services = Vec::new();
    for c in page.lines().filter(|l| l.starts_with("| ")).map(cells) {
        if c.len() != 5 {
            continue;
        }
        if c[0].starts_with("`swarm/") {
            page_services.push((c[0].clone(), c[2].clone()));
            continue;
        }
        if !c[1].starts_with('`') {
            continue;
        }
        if !c[0].is_empty() {
            let (name, size) = c[0].split_once(' ').unwrap_or((c[0].as_str(), ""));
            ty = name.to_string();
            page_sizes.push((ty.clone(), size.to_string()));
        }
        page_fields.push([ty.clone(), c[1].clone(), c[2].clone(), c[3].clone()]);
    }
    assert!(
        crate_fields.len() >= 20 && crate_sizes.len() == 4 && crate_services.len() >= 2,
        "the crate's tables were not found: {crate_fields:?} {crate_sizes:?} {crate_services:?}"
    );
    assert_eq!(page_fields, crate_fields, "field layout");
    assert_eq!(page_sizes, crate_sizes, "sizes and alignments");
    assert_eq!(page_services, crate_services, "services and payload types");
}
