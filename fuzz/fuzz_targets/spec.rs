//! Any text through the spec front end: parse, check, compile to tapes, print. It must end
//! in a model or in errors whose spans lie inside the text, never in a panic or a hang; the
//! promise is the in-tree fuzzer's (`tests/common/promises.rs`).
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;

#[path = "../../tests/common/promises.rs"]
mod promises;

fuzz_target!(|bytes: &[u8]| {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return;
    };
    // Data paths in a spec resolve against the repository's specs/, as for the reference.
    promises::front_end_holds(text, &Path::new(env!("CARGO_MANIFEST_DIR")).join("../specs"));
});
