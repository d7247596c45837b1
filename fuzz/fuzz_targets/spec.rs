//! Any text through the spec front end: parse, check, compile to tapes, print. It must end
//! in a model or in errors whose spans lie inside the text, never in a panic or a hang.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use talus::load::check_source;
use talus::spec::Source;
use talus::spec::diag::render_all;

fuzz_target!(|bytes: &[u8]| {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return;
    };
    // Data paths in a spec resolve against the repository's specs/, as for the reference.
    let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("../specs");
    let src = Source::new("fuzz.pinn", text);
    let (model, diags) = check_source(&src, &base);
    let errors = diags.iter().filter(|d| d.is_error()).count();
    assert_eq!(model.is_some(), errors == 0, "{}", render_all(&diags, &src));
    for d in &diags {
        for span in std::iter::once(d.span).chain(d.notes.iter().map(|n| n.0)) {
            assert!(span.start <= span.end && span.end <= text.len(), "{d:?}");
        }
    }
    let _ = render_all(&diags, &src);
    if let Some(m) = &model {
        let _ = talus::compile::Program::from_model(m);
        let report =
            talus::compile::report::compile_report(m, talus::compile::report::Format::Plain);
        assert!(report.contains("jet set"));
    }
});
