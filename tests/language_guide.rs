//! docs/language.md as a user reads it: every `pinn` example parses, every complete spec in
//! it (a block whose first line says "complete spec") checks and compiles, and its list of
//! built-ins is what `talus builtins` prints from the built-in table today.

use std::path::Path;

use talus::lang::Source;

const GUIDE: &str = include_str!("../docs/language.md");

/// The ```pinn blocks of the guide, with the line each starts on.
fn pinn_blocks() -> Vec<(usize, String)> {
    let mut blocks = vec![];
    let mut current: Option<(usize, String)> = None;
    for (i, line) in GUIDE.lines().enumerate() {
        match (&mut current, line.trim()) {
            (None, "```pinn") => current = Some((i + 2, String::new())),
            (Some(_), "```") => blocks.push(current.take().expect("open block")),
            (Some((_, text)), _) => {
                text.push_str(line);
                text.push('\n');
            }
            _ => {}
        }
    }
    assert!(current.is_none(), "an unclosed ```pinn block");
    blocks
}

#[test]
fn every_example_parses() {
    let blocks = pinn_blocks();
    assert!(blocks.len() >= 18, "only {} examples found", blocks.len());
    for (line, text) in &blocks {
        if let Err(d) = talus::lang::parse::parse(text) {
            let src = Source::new(
                format!("docs/language.md block at line {line}"),
                text.clone(),
            );
            panic!("{}", talus::lang::diag::render_all(&[d], &src));
        }
    }
}

#[test]
fn the_complete_specs_check_and_compile() {
    let complete: Vec<_> = pinn_blocks()
        .into_iter()
        .filter(|(_, t)| {
            t.lines()
                .next()
                .is_some_and(|l| l.contains("complete spec"))
        })
        .collect();
    assert!(
        !complete.is_empty(),
        "the tutorial's spec is marked `complete spec`"
    );
    for (line, text) in complete {
        let src = Source::new(format!("docs/language.md:{line}"), text);
        let (model, diags) = talus::load::check_source(&src, Path::new("specs"));
        let rendered = talus::lang::diag::render_all(&diags, &src);
        let model = model.unwrap_or_else(|| panic!("{rendered}"));
        assert!(diags.is_empty(), "warnings in a guide example:\n{rendered}");
        talus::compile::Program::from_model(&model).expect("compiles");
        talus::fv::from_spec::problem(&model).expect("its reference problem builds");
    }
}

#[test]
fn the_builtin_list_is_the_tables() {
    let start = GUIDE.find("<!-- builtins:start").expect("builtins block");
    let end = GUIDE.find("<!-- builtins:end").expect("builtins block end");
    let block = &GUIDE[start..end];
    let body = block
        .split_once("```text\n")
        .and_then(|(_, rest)| rest.split_once("```"))
        .map(|(body, _)| body)
        .expect("a text block inside the markers");
    assert_eq!(
        body,
        talus::expr::reference::builtins_reference(),
        "docs/language.md's built-ins differ from `talus builtins`: paste its output"
    );
}

/// The tutorial's spec is the example file the tests use, and the snapshot recipe shows the
/// test file CI runs, both verbatim.
#[test]
fn the_guides_copies_are_current() {
    let spec = std::fs::read_to_string("specs/examples/planar_chute.pinn").unwrap();
    assert!(
        GUIDE.contains(&format!("```pinn\n{spec}```")),
        "docs/language.md's tutorial differs from specs/examples/planar_chute.pinn"
    );
    let recipe = std::fs::read_to_string("tests/snapshot_recipe.rs").unwrap();
    let doc = std::fs::read_to_string("docs/snapshots.md").unwrap();
    assert!(
        doc.contains(&format!("```rust\n{recipe}```")),
        "docs/snapshots.md's recipe differs from tests/snapshot_recipe.rs"
    );
}
