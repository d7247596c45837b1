//! The CSV reader never panics: whatever the bytes, a table whose rows all have one finite
//! number per column, or an error whose line and column lie within the text. Random bytes,
//! random cells, and mutations of a real record (the test fixture) are fed to it. For a
//! longer hunt: `TALUS_FUZZ_SCALE=50 TALUS_FUZZ_SEED=3 cargo test --release --test csv_fuzz`.

mod common;

use common::promises::reader_holds;
use proptest::prelude::*;

fn config(cases: u32) -> proptest::test_runner::Config {
    common::fuzz_config(cases, 0xc5f)
}

const RECORD: &str = include_str!("specs/tiny_obs.csv");

fn cell() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<f64>().prop_map(|v| v.to_string()),
        "[-+]?[0-9]{0,4}(\\.[0-9]{0,3})?([eE][-+]?[0-9]{1,3})?",
        Just(String::new()),
        Just("nan".into()),
        Just("inf".into()),
        Just(" 1 ".into()),
        Just("\u{feff}t".into()),
        "[a-z_,\"#\r\t ]{0,6}",
    ]
}

fn table() -> impl Strategy<Value = String> {
    (
        1usize..5,
        prop::collection::vec(prop::collection::vec(cell(), 0..6), 0..8),
    )
        .prop_map(|(cols, rows)| {
            let header: Vec<String> = (0..cols).map(|c| format!("c{c}")).collect();
            let mut text = header.join(",") + "\n";
            for r in rows {
                text.push_str(&r.join(","));
                text.push('\n');
            }
            text
        })
}

proptest! {
    #![proptest_config(config(3000))]

    #[test]
    fn random_bytes(bytes in prop::collection::vec(any::<u8>(), 0..200)) {
        reader_holds(&String::from_utf8_lossy(&bytes));
    }

    #[test]
    fn random_tables(text in table()) {
        reader_holds(&text);
    }

    #[test]
    fn mutated_records(at in 0usize..RECORD.len(), len in 0usize..12, insert in cell()) {
        let at = (0..=at).rev().find(|&i| RECORD.is_char_boundary(i)).unwrap_or(0);
        let end = (at + len..=RECORD.len()).find(|&i| RECORD.is_char_boundary(i)).unwrap_or(RECORD.len());
        let text = format!("{}{insert}{}", &RECORD[..at], &RECORD[end..]);
        reader_holds(&text);
    }
}
