//! Any text as a data file: a table of finite numbers with one value per column, or an
//! error at a line and column inside the file with a bounded message, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use talus::spec::data::Table;

fuzz_target!(|bytes: &[u8]| {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return;
    };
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
                let width = text.lines().nth(e.line - 1).map_or(0, |l| l.chars().count());
                assert!(e.col <= width + 1, "col {} of {width}: {e}", e.col);
            }
            assert!(e.to_string().len() < 400, "{e}");
        }
    }
});
