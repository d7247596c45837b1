//! Any text as a data file: a table of finite numbers with one value per column, or an
//! error at a line and column inside the file with a bounded message, never a panic; the
//! promise is the in-tree fuzzer's (`tests/common/promises.rs`).
#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "../../tests/common/promises.rs"]
mod promises;

fuzz_target!(|bytes: &[u8]| {
    if let Ok(text) = std::str::from_utf8(bytes) {
        promises::reader_holds(text);
    }
});
