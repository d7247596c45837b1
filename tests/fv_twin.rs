//! The shipped twin record is exactly what `talus simulate --twin` makes from the reference
//! spec, and says in its header that it is synthetic.

use std::path::Path;

#[test]
fn shipped_twin_record_is_reproduced_by_the_reference_solver() {
    let (m, _, _) = talus::load::load(Path::new("specs/savage_hutter_curved.pinn"))
        .map_err(|e| e.render())
        .unwrap();
    let shipped = std::fs::read_to_string("data/exp73_twin.csv").unwrap();
    assert!(
        shipped.starts_with("# SYNTHETIC"),
        "the record must say it is synthetic"
    );
    let table = m.datasets[0]
        .table
        .as_ref()
        .expect("the reference spec's data exists");
    let times: Vec<f64> = table.rows.iter().map(|r| r[0]).collect();
    assert_eq!(times.len(), 16);
    let (made, warnings) = talus::fv::twin::twin_record(&m, &times, None, "test").unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    let rows = |s: &str| {
        s.lines()
            .filter(|l| !l.starts_with('#'))
            .map(String::from)
            .collect::<Vec<_>>()
    };
    assert_eq!(rows(&made), rows(&shipped));
}
