//! The crate's layers import only downward (ARCHITECTURE.md): read every `crate::` path in the
//! code under `src/` (comments excluded) and check it against the layer of the file it is in.

use std::collections::BTreeSet;
use std::fs;
use std::path::{Path, PathBuf};

/// The top-level modules a file's layer may name, by the layer's top-level module.
fn allowed(layer: &str) -> &'static [&'static str] {
    match layer {
        "model" => &["model"],
        "learn" => &["learn", "model"],
        "planner" => &["planner", "learn", "model"],
        "api" => &["api", "planner", "learn", "model"],
        // The shells' shared floor: file handling, charts, progress bars.
        "io" => &["io", "api", "planner", "learn", "model"],
        // The service and the batch runner: the library and the shared floor, never each other.
        "server" => &["server", "io", "api", "planner", "learn", "model"],
        "batch" => &["batch", "io", "api", "planner", "learn", "model"],
        // The MAVLink bridge: a shell beside them.
        "bridge" => &["bridge", "io", "api", "planner", "learn", "model"],
        // The top (with main.rs): everything.
        "cli" => &[
            "cli", "server", "batch", "bridge", "io", "api", "planner", "learn", "model",
        ],
        other => panic!(
            "src/{other} is not a known layer: add it to tests/it/layers.rs and ARCHITECTURE.md"
        ),
    }
}

/// The learning algorithms know nothing of UAVs: only the environments under `learn/env/` may
/// name the model.
fn learn_core_names_model(rel: &Path, targets: &BTreeSet<String>) -> bool {
    rel.starts_with("learn") && !rel.starts_with("learn/env") && targets.contains("model")
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The code of a file without its comments (line comments, doc comments, block comments) and
/// without the contents of string literals, so prose and messages that mention a module are not
/// read as imports.
fn code_only(src: &str) -> String {
    let b = src.as_bytes();
    let mut out = String::with_capacity(src.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'/' && b.get(i + 1) == Some(&b'/') {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if b[i] == b'/' && b.get(i + 1) == Some(&b'*') {
            let mut depth = 0;
            while i < b.len() {
                if b[i] == b'/' && b.get(i + 1) == Some(&b'*') {
                    depth += 1;
                    i += 2;
                } else if b[i] == b'*' && b.get(i + 1) == Some(&b'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
        } else if b[i] == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                i += if b[i] == b'\\' { 2 } else { 1 };
            }
            i += 1;
            out.push_str("\"\"");
        } else {
            out.push(b[i] as char);
            i += 1;
        }
    }
    out
}

/// The top-level modules named after `crate::` in a piece of code, including inside
/// `use crate::{a::x, b::{y, z}}` groups.
fn crate_targets(code: &str) -> BTreeSet<String> {
    let mut found = BTreeSet::new();
    let mut rest = code;
    while let Some(at) = rest.find("crate::") {
        let before = rest[..at].chars().last();
        rest = &rest[at + "crate::".len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue; // e.g. `skycrate::`
        }
        if let Some(group) = rest.strip_prefix('{') {
            // The top-level names of a brace group: split at depth-0 commas.
            let mut depth = 0;
            let mut item = String::new();
            for c in group.chars() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        push_head(&item, &mut found);
                        item.clear();
                        continue;
                    }
                    _ => {}
                }
                item.push(c);
            }
            push_head(&item, &mut found);
        } else {
            push_head(rest, &mut found);
        }
    }
    found
}

fn push_head(path: &str, found: &mut BTreeSet<String>) {
    let head: String = path
        .trim_start()
        .chars()
        .take_while(|c| c.is_alphanumeric() || *c == '_')
        .collect();
    if !head.is_empty() && head != "self" {
        found.insert(head);
    }
}

#[test]
fn crate_targets_reads_paths_and_groups() {
    let code = "use crate::model::World;\nuse crate::{api::X, planner::{a, b}};\nlet s = crate::learn::nn::f();";
    let want: BTreeSet<String> = ["api", "learn", "model", "planner"]
        .map(String::from)
        .into();
    assert_eq!(crate_targets(code), want);
    let no_comments = code_only("// crate::server\n/* crate::batch */ let m = \"crate::cli\";\n");
    assert!(crate_targets(&no_comments).is_empty(), "{no_comments}");
}

#[test]
fn shells_may_not_import_each_other_or_the_top() {
    for (shell, other) in [
        ("server", "batch"),
        ("server", "cli"),
        ("batch", "server"),
        ("batch", "cli"),
        ("io", "server"),
        ("io", "batch"),
        ("io", "cli"),
    ] {
        let targets = crate_targets(&format!("use crate::{other}::x;"));
        let refused: Vec<&String> = targets
            .iter()
            .filter(|t| !allowed(shell).contains(&t.as_str()))
            .collect();
        assert_eq!(
            refused.len(),
            1,
            "src/{shell} naming crate::{other} must be refused"
        );
    }
    assert!(allowed("cli").contains(&"server") && allowed("cli").contains(&"batch"));
}

#[test]
fn layers_import_only_downward() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let mut violations = Vec::new();
    let mut checked = 0;
    for path in &files {
        let rel = path.strip_prefix(&src).unwrap();
        let layer = match rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_str()
            .unwrap()
        {
            // The crate root and the binary sit above every layer.
            "lib.rs" | "main.rs" => continue,
            dir => dir.trim_end_matches(".rs").to_string(),
        };
        let targets = crate_targets(&code_only(&fs::read_to_string(path).unwrap()));
        for t in &targets {
            if !allowed(&layer).contains(&t.as_str()) {
                violations.push(format!("src/{}: imports crate::{t}", rel.display()));
            }
        }
        if learn_core_names_model(rel, &targets) {
            violations.push(format!(
                "src/{}: a learning algorithm names crate::model (only learn/env/ may)",
                rel.display()
            ));
        }
        checked += 1;
    }
    assert!(checked > 30, "only {checked} files under src/ were read");
    assert!(
        violations.is_empty(),
        "imports against the layers:\n{}",
        violations.join("\n")
    );
}

/// The binary only parses the command line and hands it to `cli`: arguments live in
/// `cli::args`, what a subcommand does in `cli::commands` (ARCHITECTURE.md).
#[test]
fn main_rs_only_parses_and_calls_cli() {
    let main =
        fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("src/main.rs")).unwrap();
    let code = code_only(&main);
    let mut named = BTreeSet::new();
    for (i, _) in code.match_indices("skycover::") {
        let rest = &code[i + "skycover::".len()..];
        let end = rest
            .find(|c: char| !(c.is_alphanumeric() || c == '_'))
            .unwrap_or(rest.len());
        named.insert(rest[..end].to_string());
    }
    assert_eq!(
        named,
        BTreeSet::from(["cli".to_string()]),
        "src/main.rs names more of the library than cli"
    );
    let lines = main.lines().count();
    assert!(
        lines <= 100,
        "src/main.rs has {lines} lines; its work belongs in src/cli/"
    );
}
