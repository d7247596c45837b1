//! The promises the fuzzers check, shared by the in-tree property tests
//! (`tests/spec_fuzz.rs`, `tests/csv_fuzz.rs`) and the libFuzzer targets (`fuzz/`, which
//! include this file by path): what the front end and the CSV reader must do with any text.
#![allow(dead_code)]

use std::path::Path;

use talus::lang::Source;
use talus::lang::data::Table;
use talus::lang::diag::render_all;
use talus::load::check_source;

/// Checks `text` and asserts the front end's promise (a model exactly when there is no
/// error; spans within the text; rendering works and is the same on a second run); returns
/// whether a model came out.
pub fn front_end_holds(text: &str, base: &Path) -> bool {
    let src = Source::new("fuzz.pinn", text);
    let (model, diags) = check_source(&src, base);
    let errors = diags.iter().filter(|d| d.is_error()).count();
    assert_eq!(
        model.is_some(),
        errors == 0,
        "a model comes out exactly when there is no error:\n{}",
        render_all(&diags, &src)
    );
    for d in &diags {
        for span in std::iter::once(d.span).chain(d.notes.iter().map(|n| n.0)) {
            assert!(
                span.start <= span.end && span.end <= text.len(),
                "span {span:?} outside a text of {} bytes: {d:?}",
                text.len()
            );
        }
        let one = d.render(&src);
        assert!(one.contains("--> fuzz.pinn:"), "{one}");
        assert!(!d.message.is_empty());
    }
    let all = render_all(&diags, &src);
    if errors > 0 {
        assert!(all.contains("could not be checked"), "{all}");
    }
    // Deterministic: the checker's hash maps are seeded anew on every run.
    let (_, again) = check_source(&src, base);
    assert_eq!(render_all(&again, &src), all);
    // What checks also compiles to tapes, or says why not, and prints: the rest of the
    // front end a spec goes through before any training.
    if let Some(m) = &model {
        let _ = talus::compile::Program::from_model(m);
        let report =
            talus::compile::report::compile_report(m, talus::compile::report::Format::Plain);
        assert!(report.contains("jet set"), "{report}");
    }
    model.is_some()
}

/// The reader's promise for `text`.
pub fn reader_holds(text: &str) {
    match Table::parse("fuzz.csv", text) {
        Ok(t) => {
            assert!(!t.columns.is_empty());
            assert_eq!(t.rows.len(), t.lines.len());
            for (row, &line) in t.rows.iter().zip(&t.lines) {
                assert_eq!(row.len(), t.columns.len(), "line {line}");
                assert!(row.iter().all(|v| v.is_finite()), "line {line}: {row:?}");
                assert!(line >= 1 && line <= text.lines().count());
            }
        }
        Err(e) => {
            let lines = text.lines().count().max(1);
            assert!(e.line <= lines, "line {} of {lines}: {e}", e.line);
            if e.line > 0 {
                let width = text
                    .lines()
                    .nth(e.line - 1)
                    .map_or(0, |l| l.chars().count());
                assert!(e.col <= width + 1, "col {} of {width}: {e}", e.col);
            }
            // Messages are bounded, whatever the cell.
            assert!(e.to_string().len() < 400, "{e}");
        }
    }
}
