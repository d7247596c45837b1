//! The snapshot recipe of docs/snapshots.md, as a user copies it into their own `tests/`:
//! the compiled residuals of a spec, every constant in full, held by an insta snapshot. A
//! change of a residual, a weight or a number shows as a diff in review. (docs/snapshots.md
//! shows this file; tests/language_guide.rs checks that it still does.)

use std::path::Path;

use talus::compile::report::Format;

#[test]
fn planar_chute_residuals() {
    let text = talus::snapshot::compiled(
        Path::new("specs/examples/planar_chute.pinn"),
        &[],
        Format::Exact,
    )
    .unwrap_or_else(|diagnostics| panic!("{diagnostics}"));
    insta::assert_snapshot!(text);
}

/// The same spec with an override, as JSON: one snapshot per variant you care about.
#[test]
fn planar_chute_steeper_as_json() {
    let text = talus::snapshot::compiled(
        Path::new("specs/examples/planar_chute.pinn"),
        &["zeta(x) = 40 deg + 0 * x"],
        Format::Json,
    )
    .unwrap_or_else(|diagnostics| panic!("{diagnostics}"));
    insta::assert_snapshot!(text);
}
