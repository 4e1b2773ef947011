//! Tidy checks, as rust-analyzer's `xtask tidy`: the rules of ARCHITECTURE.md ("Rules the tidy
//! test enforces") as tests that fail, each failure naming the file and line.
//!
//! - Which crate may depend on which ([`ALLOWED`], ARCHITECTURE.md's graph), from every
//!   `crates/*/Cargo.toml`'s `[dependencies]` (and build and target-specific ones;
//!   dev-dependencies are free: tests may build realistic inputs with any stage).
//! - Who may print (`cli`, `viewer`) and who may touch files (`io`, `pipeline`, `cli`,
//!   `viewer`), in `src/`; tests, benches and examples may do both.
//! - No workspace dependency that no crate uses.
//! - No cycle between the top-level modules of a crate.
//!
//! The source checks read Rust through a small lexer ([`tokens`]) that drops comments, string
//! and character literals (doc examples and messages may say `println!`), so they see code
//! only. Test code is found by its attribute: an item under `#[cfg(test)]` (or any `cfg`
//! whose predicate names `test` outside a `not(...)`), which is the whole `mod tests { ... }`
//! block, the file of an out-of-line `#[cfg(test)] mod name;`, or a whole file under an
//! inner `#![cfg(test)]`.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// ARCHITECTURE.md's graph: the workspace crates (by folder under `crates/`) each crate's
/// `[dependencies]` may name. `core <- io, surface, cvt, track, sim <- effects <- pipeline <-
/// cli, viewer`; `capture` uses core and io; `effects` may use `sim`, `cvt` may use `surface`.
const ALLOWED: &[(&str, &[&str])] = &[
    ("core", &[]),
    // Dev-only helpers for tests: no crate lists it, so none may name it in [dependencies].
    ("test-support", &["core"]),
    ("io", &["core"]),
    ("surface", &["core"]),
    ("cvt", &["core", "surface"]),
    ("track", &["core"]),
    ("sim", &["core"]),
    ("capture", &["core", "io"]),
    ("effects", &["core", "sim"]),
    ("pipeline", &["core", "io", "surface", "capture", "cvt", "track", "sim", "effects"]),
    ("viewer", &["core", "io", "surface", "capture", "cvt", "track", "sim", "effects", "pipeline"]),
    // The workloads and tables of `cargo bench` and `tessera bench`: only the CLI names it.
    ("bench", &["core", "io", "surface", "capture", "cvt", "track", "sim", "effects", "pipeline"]),
    (
        "cli",
        &[
            "core", "io", "surface", "capture", "cvt", "track", "sim", "effects", "pipeline",
            "viewer", "bench",
        ],
    ),
];

/// The crates whose `src/` may print (test-support is test code: its GPU-skip banner).
const MAY_PRINT: &[&str] = &["cli", "viewer", "test-support"];

/// The crates whose `src/` may use `std::fs`.
const MAY_TOUCH_FILES: &[&str] = &["io", "pipeline", "bench", "cli", "viewer", "test-support"];

/// The macros that print.
const PRINT_MACROS: &[&str] = &["println", "eprintln", "print", "eprint", "dbg"];

/// Module cycles known and being fixed elsewhere: (crate folder, the modules tied in the cycle,
/// sorted). Each must still be there (the test says so when one is gone, so the entry goes).
const KNOWN_CYCLES: &[(&str, &[&str])] = &[];

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A path relative to the repository root, for messages.
fn rel(path: &Path) -> String {
    path.strip_prefix(root()).unwrap_or(path).display().to_string()
}

/// The workspace crates: folder name under `crates/` and manifest path, sorted.
fn crates() -> Vec<(String, PathBuf)> {
    let mut out: Vec<(String, PathBuf)> = std::fs::read_dir(root().join("crates"))
        .expect("crates/ is readable")
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.join("Cargo.toml").is_file())
        .map(|p| (p.file_name().unwrap_or_default().to_string_lossy().into_owned(), p))
        .collect();
    out.sort();
    assert!(out.len() >= 4, "expected the workspace crates under crates/, found {out:?}");
    out
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", rel(path)))
}

fn parse_toml(path: &Path) -> toml::Table {
    read(path).parse().unwrap_or_else(|e| panic!("{}: {e}", rel(path)))
}

/// The line (1-based) of a manifest where `key` is declared inside table `[section]` (or as
/// `[section.key]`), for messages; 0 when not found.
fn manifest_line(text: &str, section: &str, key: &str) -> usize {
    let mut in_section = false;
    for (i, line) in text.lines().enumerate() {
        let t = line.trim();
        if t.starts_with('[') {
            let name = t.trim_matches(|c| c == '[' || c == ']').trim();
            if name == format!("{section}.{key}") {
                return i + 1;
            }
            in_section = name == section;
            continue;
        }
        if in_section {
            let rest = t.strip_prefix(key).unwrap_or("-");
            if rest.starts_with(['.', ' ', '=']) {
                return i + 1;
            }
        }
    }
    0
}

/// Every dependency table of a manifest: (section name as written, table), normal and build
/// dependencies including target-specific ones; with `dev`, dev-dependencies too.
fn dependency_tables(manifest: &toml::Table, dev: bool) -> Vec<(String, toml::Table)> {
    let mut kinds = vec!["dependencies", "build-dependencies"];
    if dev {
        kinds.push("dev-dependencies");
    }
    let mut out = Vec::new();
    for kind in &kinds {
        if let Some(t) = manifest.get(*kind).and_then(|v| v.as_table()) {
            out.push((kind.to_string(), t.clone()));
        }
    }
    if let Some(targets) = manifest.get("target").and_then(|v| v.as_table()) {
        for (cfg, t) in targets {
            for kind in &kinds {
                if let Some(t) = t.get(*kind).and_then(|v| v.as_table()) {
                    out.push((format!("target.{cfg}.{kind}"), t.clone()));
                }
            }
        }
    }
    out
}

#[test]
fn crates_depend_only_as_architecture_md_draws() {
    let allowed: BTreeMap<&str, &[&str]> = ALLOWED.iter().copied().collect();
    let folders: BTreeMap<String, String> = crates()
        .iter()
        .map(|(name, dir)| {
            let m = parse_toml(&dir.join("Cargo.toml"));
            let package = m
                .get("package")
                .and_then(|p| p.get("name"))
                .and_then(|n| n.as_str())
                .unwrap_or_default()
                .to_string();
            (package, name.clone())
        })
        .collect();
    let mut errors = String::new();
    for (name, dir) in crates() {
        let path = dir.join("Cargo.toml");
        let text = read(&path);
        let Some(may) = allowed.get(name.as_str()) else {
            let _ = writeln!(
                errors,
                "{}:1: crate `{name}` is not in ARCHITECTURE.md's dependency graph (add it there \
                 and to ALLOWED in tests/tidy.rs)",
                rel(&path)
            );
            continue;
        };
        for (section, table) in dependency_tables(&parse_toml(&path), false) {
            for (key, value) in &table {
                let package = value.get("package").and_then(|p| p.as_str()).unwrap_or(key);
                let Some(folder) = folders.get(package) else { continue };
                if !may.contains(&folder.as_str()) {
                    let _ = writeln!(
                        errors,
                        "{}:{}: `{name}` depends on `{folder}` ([{section}] {key}); \
                         ARCHITECTURE.md lets it use only {may:?} (dev-dependencies are free)",
                        rel(&path),
                        manifest_line(&text, &section, key)
                    );
                }
            }
        }
    }
    assert!(errors.is_empty(), "dependencies against ARCHITECTURE.md's graph:\n{errors}");
}

#[test]
fn every_workspace_dependency_is_used() {
    let root_manifest = root().join("Cargo.toml");
    let text = read(&root_manifest);
    let manifest = parse_toml(&root_manifest);
    let declared = manifest
        .get("workspace")
        .and_then(|w| w.get("dependencies"))
        .and_then(|d| d.as_table())
        .cloned()
        .unwrap_or_default();
    assert!(!declared.is_empty(), "no [workspace.dependencies] in Cargo.toml");
    let mut manifests = vec![manifest];
    manifests.extend(crates().iter().map(|(_, dir)| parse_toml(&dir.join("Cargo.toml"))));
    let mut used = BTreeSet::new();
    for m in &manifests {
        for (_, table) in dependency_tables(m, true) {
            for (key, value) in table {
                if value.get("workspace").and_then(|w| w.as_bool()) == Some(true) {
                    used.insert(key);
                }
            }
        }
    }
    let mut errors = String::new();
    for key in declared.keys().filter(|k| !used.contains(*k)) {
        let _ = writeln!(
            errors,
            "Cargo.toml:{}: workspace dependency `{key}` is used by no crate; remove it",
            manifest_line(&text, "workspace.dependencies", key)
        );
    }
    assert!(errors.is_empty(), "unused workspace dependencies:\n{errors}");
}

// ---- Reading Rust -----------------------------------------------------------------------

/// A token of code: an identifier or keyword, `::`, or one punctuation character. Comments,
/// string, byte-string and character literals produce no token (a literal leaves a `"`).
#[derive(Debug, Clone, PartialEq)]
struct Token {
    text: String,
    line: usize,
}

/// The tokens of Rust source, without comments and literals' contents.
fn tokens(src: &str) -> Vec<Token> {
    let c: Vec<char> = src.chars().collect();
    let mut out = Vec::new();
    let mut line = 1;
    let mut i = 0;
    // Skips a quoted literal whose opening quote is at `i`, counting lines; returns the index
    // after the closing quote.
    let skip_quoted = |mut i: usize, quote: char, line: &mut usize| -> usize {
        i += 1;
        while i < c.len() && c[i] != quote {
            if c[i] == '\\' {
                i += 1;
            }
            if c.get(i) == Some(&'\n') {
                *line += 1;
            }
            i += 1;
        }
        i + 1
    };
    while i < c.len() {
        let ch = c[i];
        let next = c.get(i + 1).copied();
        if ch == '\n' {
            line += 1;
            i += 1;
        } else if ch.is_whitespace() {
            i += 1;
        } else if ch == '/' && next == Some('/') {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if ch == '/' && next == Some('*') {
            let mut depth = 0;
            while i < c.len() {
                if c[i] == '/' && c.get(i + 1) == Some(&'*') {
                    depth += 1;
                    i += 2;
                } else if c[i] == '*' && c.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    if c[i] == '\n' {
                        line += 1;
                    }
                    i += 1;
                }
            }
        } else if ch == '"' {
            out.push(Token { text: "\"".into(), line });
            i = skip_quoted(i, '"', &mut line);
        } else if ch == '\'' {
            // A character literal ('a', '\n', '\u{7f}') or a lifetime ('a).
            if next == Some('\\') || c.get(i + 2) == Some(&'\'') {
                i = skip_quoted(i, '\'', &mut line);
            } else {
                i += 1;
            }
        } else if ch.is_alphanumeric() || ch == '_' {
            let start = i;
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                i += 1;
            }
            let word: String = c[start..i].iter().collect();
            // Raw strings: r"..", r#".."#, br"..", cr#".."#.
            let hashes = c[i..].iter().take_while(|&&h| h == '#').count();
            if matches!(word.as_str(), "r" | "br" | "cr") && c.get(i + hashes) == Some(&'"') {
                i += hashes + 1;
                let close: Vec<char> =
                    std::iter::once('"').chain(std::iter::repeat_n('#', hashes)).collect();
                while i < c.len() && !c[i..].starts_with(&close) {
                    if c[i] == '\n' {
                        line += 1;
                    }
                    i += 1;
                }
                i += close.len();
                out.push(Token { text: "\"".into(), line });
            } else if matches!(word.as_str(), "b" | "c") && c.get(i) == Some(&'"') {
                out.push(Token { text: "\"".into(), line });
                i = skip_quoted(i, '"', &mut line);
            } else if word == "b" && c.get(i) == Some(&'\'') {
                i = skip_quoted(i, '\'', &mut line);
            } else {
                out.push(Token { text: word, line });
            }
        } else if ch == ':' && next == Some(':') {
            out.push(Token { text: "::".into(), line });
            i += 2;
        } else {
            out.push(Token { text: ch.to_string(), line });
            i += 1;
        }
    }
    out
}

/// The index just past the token that closes the bracket opened at `open`.
fn matching(t: &[Token], open: usize) -> usize {
    let mut depth = 0i32;
    for (k, tok) in t.iter().enumerate().skip(open) {
        match tok.text.as_str() {
            "(" | "[" | "{" => depth += 1,
            ")" | "]" | "}" => {
                depth -= 1;
                if depth == 0 {
                    return k + 1;
                }
            }
            _ => {}
        }
    }
    t.len()
}

/// Whether the attribute's tokens (between `[` and `]`) are a `cfg` that needs `test`.
fn is_test_cfg(attr: &[Token]) -> bool {
    attr.first().is_some_and(|t| t.text == "cfg")
        && attr.iter().any(|t| t.text == "test")
        && !attr.iter().any(|t| t.text == "not")
}

/// A file's code with test code removed: the tokens outside `#[cfg(test)]` items, and the
/// names of out-of-line modules declared under `#[cfg(test)]` (their files are test code).
struct Code {
    tokens: Vec<Token>,
    test_modules: Vec<String>,
}

fn code(src: &str) -> Code {
    let t = tokens(src);
    let mut kept = Vec::new();
    let mut test_modules = Vec::new();
    let mut i = 0;
    while i < t.len() {
        let inner = t.get(i + 1).is_some_and(|x| x.text == "!");
        let bracket = if inner { i + 2 } else { i + 1 };
        if t[i].text == "#" && t.get(bracket).is_some_and(|x| x.text == "[") {
            let end = matching(&t, bracket);
            if is_test_cfg(&t[bracket + 1..end.saturating_sub(1)]) {
                if inner {
                    // `#![cfg(test)]`: the whole file (or block) is test code.
                    return Code { tokens: Vec::new(), test_modules };
                }
                // Skip the item: further attributes, then up to its `;` or its block.
                let mut k = end;
                loop {
                    match t.get(k).map(|x| x.text.as_str()) {
                        None => break,
                        Some("#") => k = matching(&t, k + 1),
                        Some(";") => {
                            k += 1;
                            break;
                        }
                        Some("{") => {
                            k = matching(&t, k);
                            break;
                        }
                        Some("(" | "[") => k = matching(&t, k),
                        Some("mod") => {
                            if let Some(name) = t.get(k + 1)
                                && t.get(k + 2).is_some_and(|x| x.text == ";")
                            {
                                test_modules.push(name.text.clone());
                            }
                            k += 1;
                        }
                        Some(_) => k += 1,
                    }
                }
                i = k;
                continue;
            }
        }
        kept.push(t[i].clone());
        i += 1;
    }
    Code { tokens: kept, test_modules }
}

/// A crate's source files that are not test code: (path, code).
fn source_files(crate_dir: &Path) -> Vec<(PathBuf, Code)> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else { return };
        for e in entries.filter_map(|e| e.ok()) {
            let p = e.path();
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }
    let mut paths = Vec::new();
    walk(&crate_dir.join("src"), &mut paths);
    paths.sort();
    let mut files: Vec<(PathBuf, Code)> =
        paths.into_iter().map(|p| (p.clone(), code(&read(&p)))).collect();
    // Files of out-of-line test modules: `name.rs` or `name/` beside a `mod.rs`/`lib.rs`/
    // `main.rs`, else in the folder named after the declaring file.
    let mut test_paths: Vec<PathBuf> = Vec::new();
    for (path, code) in &files {
        let parent = path.parent().unwrap_or(path);
        let stem = path.file_stem().unwrap_or_default().to_string_lossy();
        let dir = if matches!(stem.as_ref(), "mod" | "lib" | "main") {
            parent.to_path_buf()
        } else {
            parent.join(stem.as_ref())
        };
        for m in &code.test_modules {
            test_paths.push(dir.join(format!("{m}.rs")));
            test_paths.push(dir.join(m));
        }
    }
    files.retain(|(p, _)| !test_paths.iter().any(|t| p.starts_with(t)));
    files
}

/// Where the tokens name one of `names` as a macro call (`name!`): the lines.
fn macro_calls(code: &Code, names: &[&str]) -> Vec<(usize, String)> {
    let t = &code.tokens;
    (0..t.len().saturating_sub(1))
        .filter(|&k| names.contains(&t[k].text.as_str()) && t[k + 1].text == "!")
        .filter(|&k| k == 0 || t[k - 1].text != "macro_rules")
        .map(|k| (t[k].line, format!("{}!", t[k].text)))
        .collect()
}

/// Where the tokens use `std::fs`: `std::fs` itself or `fs` inside a `std::{...}` group.
fn std_fs_uses(code: &Code) -> Vec<usize> {
    let t = &code.tokens;
    let mut lines = Vec::new();
    for k in 0..t.len() {
        if t[k].text != "std" || t.get(k + 1).is_none_or(|x| x.text != "::") {
            continue;
        }
        match t.get(k + 2).map(|x| x.text.as_str()) {
            Some("fs") => lines.push(t[k].line),
            Some("{") => {
                let end = matching(t, k + 2);
                let mut depth = 0;
                for x in &t[k + 2..end] {
                    match x.text.as_str() {
                        "{" => depth += 1,
                        "}" => depth -= 1,
                        "fs" if depth == 1 => lines.push(x.line),
                        _ => {}
                    }
                }
            }
            _ => {}
        }
    }
    lines
}

fn check_sources(rule: &str, may: &[&str], find: impl Fn(&Code) -> Vec<(usize, String)>) {
    let mut errors = String::new();
    for (name, dir) in crates() {
        if may.contains(&name.as_str()) {
            continue;
        }
        for (path, code) in source_files(&dir) {
            for (line, what) in find(&code) {
                let _ = writeln!(errors, "{}:{line}: {what} in `{name}`", rel(&path));
            }
        }
    }
    assert!(errors.is_empty(), "{rule} (ARCHITECTURE.md), but:\n{errors}");
}

#[test]
fn only_cli_and_viewer_print() {
    check_sources(
        "only `cli` and `viewer` print; libraries return what they have to say",
        MAY_PRINT,
        |code| macro_calls(code, PRINT_MACROS),
    );
}

#[test]
fn only_io_pipeline_cli_and_viewer_touch_files() {
    check_sources(
        "only `io`, `pipeline` (its cache), `cli` and `viewer` touch files",
        MAY_TOUCH_FILES,
        |code| std_fs_uses(code).into_iter().map(|l| (l, "std::fs".to_string())).collect(),
    );
}

/// The parts that a stage function composes, which a front end must not compose itself: the
/// CLI calls the stage (`tessellate_surface`, `tessera_track::track`, `run_scene`,
/// `render_shot`, the bench workloads), never the shape, the CVT loop, the tracker's
/// frame-by-frame API, the reconstruction or the simulation world.
const STAGE_PARTS: &[&str] = &[
    "Shape",
    "tessellate",
    "tessellate_with",
    "optimize",
    "random_sites",
    "CpuEvaluator",
    "reconstruct",
    "estimate_normals",
    "marching_cubes_baseline",
    "Tracker",
    "fit_frame",
    "SimWorld",
    "Recorder",
    "EffectStack",
    "run_shot",
    "cell_tracks",
];

/// Where the tokens name one of `names` (as a path segment or a call).
fn names_used(code: &Code, names: &[&str]) -> Vec<(usize, String)> {
    code.tokens
        .iter()
        .filter(|t| names.contains(&t.text.as_str()))
        .map(|t| (t.line, t.text.clone()))
        .collect()
}

#[test]
fn the_cli_holds_no_algorithm() {
    let mut errors = String::new();
    let cli = root().join("crates/cli");
    for (path, code) in source_files(&cli) {
        for (line, what) in names_used(&code, STAGE_PARTS) {
            let _ = writeln!(errors, "{}:{line}: `{what}`", rel(&path));
        }
    }
    assert!(
        errors.is_empty(),
        "`cli` holds no algorithm (ARCHITECTURE.md): it calls the stage functions of the \
         library crates, not the parts they compose, but:\n{errors}"
    );
}

#[test]
fn the_algorithm_check_sees_stage_parts() {
    let src = code("fn f() { let s = Shape::from_mesh(m); let r = tessera_cvt::tessellate(&s); }");
    let found: Vec<String> = names_used(&src, STAGE_PARTS).into_iter().map(|(_, n)| n).collect();
    assert_eq!(found, ["Shape", "tessellate"]);
    assert!(names_used(&code("fn f() { tessellate_surface(x) }"), STAGE_PARTS).is_empty());
}

// ---- Module cycles ----------------------------------------------------------------------

/// One `use` tree's leaves after a prefix: for each, its first path segment and the name it
/// binds (the last segment or the `as` alias). `t[start]` is the token after the prefix's
/// `::` (or after `use`).
fn use_leaves(t: &[Token], start: usize, end: usize) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut k = start;
    while k < end {
        if t[k].text == "{" {
            let close = matching(t, k).min(end);
            let mut from = k + 1;
            let mut depth = 0;
            for j in k + 1..close {
                match t[j].text.as_str() {
                    "{" => depth += 1,
                    "}" if depth > 0 => depth -= 1,
                    "," | "}" if depth == 0 => {
                        out.extend(use_leaves(t, from, j));
                        from = j + 1;
                    }
                    _ => {}
                }
            }
            return out;
        }
        // A simple path: first segment, then `::` pairs, maybe `as alias`, maybe a group.
        let first = t[k].text.clone();
        let mut last = first.clone();
        let mut j = k + 1;
        while j + 1 < end && t[j].text == "::" {
            if t[j + 1].text == "{" {
                let inner = use_leaves(t, j + 1, end);
                return inner.into_iter().map(|(_, bound)| (first.clone(), bound)).collect();
            }
            last = t[j + 1].text.clone();
            j += 2;
        }
        if j + 1 < end && t[j].text == "as" {
            last = t[j + 1].text.clone();
        }
        out.push((first, last));
        k = end;
    }
    out
}

/// A crate's top-level modules (out-of-line `mod NAME;` of its root file) and what its root
/// re-exports from them (bound name -> module).
fn crate_modules(root_file: &Code) -> (BTreeSet<String>, BTreeMap<String, String>) {
    let t = &root_file.tokens;
    let mut modules = BTreeSet::new();
    let mut depth = 0;
    for k in 0..t.len() {
        match t[k].text.as_str() {
            "{" => depth += 1,
            "}" => depth -= 1,
            "mod" if depth == 0 => {
                if let Some(name) = t.get(k + 1)
                    && t.get(k + 2).is_some_and(|x| x.text == ";")
                {
                    modules.insert(name.text.clone());
                }
            }
            _ => {}
        }
    }
    let mut reexports = BTreeMap::new();
    depth = 0;
    for k in 0..t.len() {
        match t[k].text.as_str() {
            "{" => depth += 1,
            "}" => depth -= 1,
            "use" if depth == 0 => {
                let end = (k..t.len()).find(|&j| t[j].text == ";").unwrap_or(t.len());
                let mut start = k + 1;
                if matches!(t.get(start).map(|x| x.text.as_str()), Some("crate" | "self"))
                    && t.get(start + 1).is_some_and(|x| x.text == "::")
                {
                    start += 2;
                }
                for (first, bound) in use_leaves(t, start, end) {
                    if modules.contains(&first) && bound != "*" {
                        reexports.insert(bound, first);
                    }
                }
            }
            _ => {}
        }
    }
    (modules, reexports)
}

/// The top-level module a file of `src/` belongs to (`src/ply/read.rs` -> `ply`), or `None`
/// for the root file.
fn module_of(src: &Path, file: &Path) -> Option<String> {
    let rel = file.strip_prefix(src).ok()?;
    let mut parts = rel.components();
    let first = parts.next()?.as_os_str().to_string_lossy().into_owned();
    if parts.next().is_some() {
        return Some(first);
    }
    let stem = first.trim_end_matches(".rs");
    (!matches!(stem, "lib" | "main")).then(|| stem.to_string())
}

/// The module graph of one crate: module -> module it refers to -> first place it does.
type Graph = BTreeMap<String, BTreeMap<String, (PathBuf, usize)>>;

fn module_graph(crate_dir: &Path) -> Graph {
    let src = crate_dir.join("src");
    let files = source_files(crate_dir);
    let root_file = ["lib.rs", "main.rs"]
        .iter()
        .find_map(|f| files.iter().find(|(p, _)| *p == src.join(f)))
        .map(|(_, c)| c);
    let Some(root_file) = root_file else { return Graph::new() };
    let (modules, reexports) = crate_modules(root_file);
    let mut graph = Graph::new();
    for (path, code) in &files {
        let Some(from) = module_of(&src, path) else { continue };
        let t = &code.tokens;
        for k in 0..t.len() {
            let is_crate_path = t[k].text == "crate"
                && t.get(k + 1).is_some_and(|x| x.text == "::")
                && (k == 0 || t[k - 1].text != "$");
            if !is_crate_path {
                continue;
            }
            let end = (k + 2..t.len())
                .find(|&j| matches!(t[j].text.as_str(), ";" | "(" | ")" | "<" | "=" | "!"))
                .unwrap_or(t.len());
            for (first, bound) in use_leaves(t, k + 2, end) {
                let target = if modules.contains(&first) {
                    Some(first)
                } else {
                    reexports.get(&first).or_else(|| reexports.get(&bound)).cloned()
                };
                if let Some(to) = target
                    && to != from
                {
                    graph
                        .entry(from.clone())
                        .or_default()
                        .entry(to)
                        .or_insert((path.clone(), t[k].line));
                }
            }
        }
    }
    graph
}

/// The cycles of a graph: each strongly connected component of more than one module (Tarjan's
/// algorithm; sorted) with one ring through it from its first module.
fn cycles(graph: &Graph) -> Vec<(Vec<String>, Vec<String>)> {
    struct Tarjan<'a> {
        graph: &'a Graph,
        index: BTreeMap<&'a str, usize>,
        low: BTreeMap<&'a str, usize>,
        stack: Vec<&'a str>,
        components: Vec<BTreeSet<String>>,
    }
    impl<'a> Tarjan<'a> {
        fn visit(&mut self, v: &'a str) {
            let i = self.index.len();
            self.index.insert(v, i);
            self.low.insert(v, i);
            self.stack.push(v);
            let graph: &'a Graph = self.graph;
            for w in graph.get(v).into_iter().flat_map(|e| e.keys()) {
                let w = w.as_str();
                if !self.index.contains_key(w) {
                    self.visit(w);
                    let lw = self.low[w];
                    let lv = self.low.get_mut(v).expect("visited");
                    *lv = (*lv).min(lw);
                } else if self.stack.contains(&w) {
                    let iw = self.index[w];
                    let lv = self.low.get_mut(v).expect("visited");
                    *lv = (*lv).min(iw);
                }
            }
            if self.low[v] == self.index[v] {
                let mut component = BTreeSet::new();
                while let Some(w) = self.stack.pop() {
                    component.insert(w.to_string());
                    if w == v {
                        break;
                    }
                }
                if component.len() > 1 {
                    self.components.push(component);
                }
            }
        }
    }
    let mut tarjan = Tarjan {
        graph,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        components: Vec::new(),
    };
    for v in graph.keys() {
        if !tarjan.index.contains_key(v.as_str()) {
            tarjan.visit(v);
        }
    }
    // A cycle through each component: a breadth-first search from its first module back to it.
    tarjan
        .components
        .iter()
        .map(|component| {
            let start = component.first().expect("non-empty").clone();
            let mut parent: BTreeMap<String, String> = BTreeMap::new();
            let mut queue = std::collections::VecDeque::from([start.clone()]);
            let mut last = start.clone();
            'search: while let Some(v) = queue.pop_front() {
                for w in graph.get(&v).into_iter().flat_map(|e| e.keys()) {
                    if w == &start {
                        last = v.clone();
                        break 'search;
                    }
                    if component.contains(w) && !parent.contains_key(w) {
                        parent.insert(w.clone(), v.clone());
                        queue.push_back(w.clone());
                    }
                }
            }
            let mut path = vec![last.clone()];
            while let Some(p) = parent.get(path.last().expect("non-empty")) {
                path.push(p.clone());
            }
            path.reverse();
            (component.iter().cloned().collect(), path)
        })
        .collect()
}

#[test]
fn no_module_cycles_within_a_crate() {
    let mut errors = String::new();
    let mut known_seen = BTreeSet::new();
    for (name, dir) in crates() {
        let graph = module_graph(&dir);
        for (component, cycle) in cycles(&graph) {
            let known = KNOWN_CYCLES.iter().position(|(c, m)| *c == name && *m == component);
            if let Some(k) = known {
                known_seen.insert(k);
                continue;
            }
            let mut ring = cycle.clone();
            ring.push(cycle[0].clone());
            let _ = writeln!(
                errors,
                "crate `{name}`: modules {} depend on each other, for one {}",
                component.join(", "),
                ring.join(" -> ")
            );
            for pair in ring.windows(2) {
                let (path, line) = &graph[&pair[0]][&pair[1]];
                let _ = writeln!(
                    errors,
                    "  {}:{line}: `{}` refers to module `{}`",
                    rel(path),
                    pair[0],
                    pair[1]
                );
            }
        }
    }
    for (k, (name, modules)) in KNOWN_CYCLES.iter().enumerate() {
        if !known_seen.contains(&k) {
            let _ = writeln!(
                errors,
                "tests/tidy.rs: the known cycle {modules:?} of `{name}` is gone; remove it from \
                 KNOWN_CYCLES"
            );
        }
    }
    assert!(
        errors.is_empty(),
        "module cycles (move what both sides share into the module it belongs to, so the \
         dependency goes one way; `pub use` keeps public paths):\n{errors}"
    );
}

// ---- The checks themselves can fail -----------------------------------------------------

#[test]
fn the_reader_sees_code_and_leaves_tests_comments_and_strings() {
    let src = r####"
//! Docs may say println!("x") and std::fs::read.
/* A block /* nested */ println!("no") */
use std::{fs, io};
fn f() -> &'static str {
    let _c = '"';
    let _r = r#"println!("in a raw string") std::fs"#;
    eprintln!("real");
    "println!(\"in a string\")"
}
#[cfg(test)]
mod tests {
    fn g() { println!("test code"); std::fs::read("x"); }
}
#[cfg(not(test))]
fn h() { dbg!(1); }
#[cfg(test)]
mod more;
"####;
    let code = code(src);
    assert_eq!(
        macro_calls(&code, PRINT_MACROS),
        vec![(8, "eprintln!".to_string()), (16, "dbg!".to_string())]
    );
    assert_eq!(std_fs_uses(&code), vec![4]);
    assert_eq!(code.test_modules, vec!["more".to_string()]);
}

#[test]
fn the_cycle_check_finds_a_cycle_through_reexports() {
    let lib = code("pub mod a;\npub mod b;\nmod c;\npub use b::{Thing, other::Other as O};\n");
    let (modules, reexports) = crate_modules(&lib);
    assert_eq!(modules.into_iter().collect::<Vec<_>>(), ["a", "b", "c"]);
    assert_eq!(reexports.get("Thing").map(String::as_str), Some("b"));
    assert_eq!(reexports.get("O").map(String::as_str), Some("b"));
    let uses = tokens("use crate::{a::X, Thing};");
    assert_eq!(
        use_leaves(&uses, 3, uses.len() - 1),
        vec![("a".to_string(), "X".to_string()), ("Thing".to_string(), "Thing".to_string())]
    );
    let mut graph = Graph::new();
    let at = (PathBuf::from("x.rs"), 1);
    graph.entry("a".into()).or_default().insert("b".into(), at.clone());
    graph.entry("b".into()).or_default().insert("c".into(), at.clone());
    graph.entry("c".into()).or_default().insert("a".into(), at.clone());
    graph.entry("c".into()).or_default().insert("d".into(), at);
    let abc: Vec<String> = vec!["a".into(), "b".into(), "c".into()];
    assert_eq!(cycles(&graph), vec![(abc.clone(), abc)]);
}
