//! `--set name=value` overrides: each kind of setting, and bad overrides as diagnostics.

use std::path::Path;

use talus::expr::print::plain;
use talus::lang::model::{LrSchedule, Optimiser, PointSet, Windows};
use talus::lang::overrides::Override;
use talus::load::load_with;

fn load(sets: &[&str]) -> Result<talus::lang::Model, String> {
    let o: Vec<Override> = sets.iter().map(|s| Override::parse(s).unwrap()).collect();
    load_with(Path::new("specs/savage_hutter_curved.pinn"), &o)
        .map(|(m, _, _)| m)
        .map_err(|e| e.render())
}

#[test]
fn overrides_reach_every_kind_of_setting() {
    let m = load(&[
        "delta=30 deg",
        "pde.weight=1",
        "ic.count=100",
        "curriculum.windows=[1, 14]",
        "curriculum.steps=10",
        "anneal.lr=cosine(1e-2, 1e-4)",
        "network.hidden=[16; 2]",
        "data.t=[0.9, 3.4]",
    ])
    .unwrap();
    assert!((m.constant("delta").unwrap() - 30f64.to_radians()).abs() < 1e-15);
    let pde = m.losses.iter().find(|t| t.name == "pde").unwrap();
    assert_eq!(plain(&m.graph, pde.weight), "1");
    let ic = m.losses.iter().find(|t| t.name == "ic").unwrap();
    assert!(matches!(ic.points, PointSet::Slice { n: 100, .. }));
    let cur = m.phases.iter().find(|p| p.name == "curriculum").unwrap();
    assert_eq!(cur.windows, Windows::Stages(vec![(1.0, 5), (14.0, 5)]));
    let anneal = m.phases.iter().find(|p| p.name == "anneal").unwrap();
    assert!(
        matches!(anneal.optimiser, Optimiser::Adam { lr: LrSchedule::Cosine { from, to }, .. } if from == 1e-2 && to == 1e-4)
    );
    assert_eq!(m.network.hidden, vec![16, 16]);
    let data = m.losses.iter().find(|t| t.name == "data").unwrap();
    match &data.points {
        PointSet::Rows(sel) => assert_eq!(sel.by, Some(("t".to_string(), vec![0.9, 3.4]))),
        other => panic!("{other:?}"),
    }
}

#[test]
fn unknown_override_names_are_reported_with_a_suggestion() {
    let err = load(&["detla=3"]).unwrap_err();
    assert!(err.contains("unknown setting `detla`"), "{err}");
    assert!(err.contains("did you mean `delta`?"), "{err}");
    assert!(err.contains("# --set detla = 3"), "{err}");
}

#[test]
fn bad_override_values_are_checked_like_spec_text() {
    let err = load(&["curriculum.windows=[4, 2]"]).unwrap_err();
    assert!(err.contains("curriculum windows must increase"), "{err}");
    let err = load(&["pde.weight=1 +"]).unwrap_err();
    assert!(err.contains("# --set pde.weight = 1 +"), "{err}");
    let err = load(&["ic.count=0"]).unwrap_err();
    assert!(err.contains("has no points"), "{err}");
    assert!(Override::parse("novalue").is_err());
}

#[test]
fn a_warm_up_is_a_step_count_of_an_adam_phase() {
    let m = load(&["curriculum.warmup=200"]).unwrap();
    let p = m.phases.iter().find(|p| p.name == "curriculum").unwrap();
    assert_eq!(p.warmup, 200);
    assert!(
        m.phases
            .iter()
            .filter(|p| p.name != "curriculum")
            .all(|p| p.warmup == 0)
    );
    let err = load(&["polish.warmup=10"]).unwrap_err();
    assert!(
        err.contains("L-BFGS has no learning-rate schedule to warm up"),
        "{err}"
    );
    let err = load(&["curriculum.warmup=2.5"]).unwrap_err();
    assert!(err.contains("whole number of steps"), "{err}");
    let err = load(&["curriculum.warmpu=2"]).unwrap_err();
    assert!(err.contains("warmup"), "{err}");
}

#[test]
fn gradient_clipping_is_a_positive_norm_of_an_adam_optimiser() {
    let m = load(&["curriculum.clip=10"]).unwrap();
    let p = m.phases.iter().find(|p| p.name == "curriculum").unwrap();
    assert!(matches!(p.optimiser, Optimiser::Adam { clip: Some(c), .. } if c == 10.0));
    let summary = talus::lang::summary::summary(&m);
    assert!(summary.contains("clip 10"), "{summary}");
    for bad in ["curriculum.clip=0", "curriculum.clip=-1"] {
        let err = load(&[bad]).unwrap_err();
        assert!(
            err.contains("the clipping norm must be a positive number"),
            "{err}"
        );
    }
    let err = load(&["polish.clip=1"]).unwrap_err();
    assert!(err.contains("clip"), "{err}");
}

/// A function is overridden with its parameters named (`h0(y) = ...` may rename them);
/// `--set h0=1` would silently make it a constant, and is refused with the form to write.
#[test]
fn a_function_is_overridden_with_its_parameters() {
    let m = load(&["h0(y)=max(0, 1 - (y - 1)^2)"]).unwrap();
    let f = m.functions.iter().find(|(n, _)| n == "h0").unwrap();
    assert_eq!(f.1, vec!["y".to_string()]);
    let err = load(&["h0=1"]).unwrap_err();
    assert!(err.contains("`h0` is a function of (x)"), "{err}");
    assert!(err.contains("write --set 'h0(x)=...'"), "{err}");
    let err = load(&["h0(x, y)=1"]).unwrap_err();
    assert!(err.contains("takes 1 parameter(s), not 2"), "{err}");
    let err = load(&["h(x)=zh^2"]).unwrap_err();
    assert!(err.contains("`h` is not a function"), "{err}");
}

#[test]
fn a_param_takes_a_new_start_or_bounds_or_is_fixed_to_a_constant() {
    let load_delta = |sets: &[&str]| {
        let o: Vec<Override> = sets.iter().map(|s| Override::parse(s).unwrap()).collect();
        load_with(Path::new("specs/examples/delta_inverse.pinn"), &o)
            .map(|(m, _, _)| m)
            .map_err(|e| e.render())
    };
    let m = load_delta(&["delta.init=34 deg", "delta.hi=45 deg"]).unwrap();
    let p = &m.params[0];
    assert_eq!(p.name, "delta");
    assert!((p.init - 34f64.to_radians()).abs() < 1e-15);
    assert!((p.hi - 45f64.to_radians()).abs() < 1e-15);
    assert!((p.lo - 10f64.to_radians()).abs() < 1e-15);
    // Fixed: no param left, a constant in its place.
    let m = load_delta(&["delta=29 deg"]).unwrap();
    assert!(m.params.is_empty());
    assert!((m.constant("delta").unwrap() - 29f64.to_radians()).abs() < 1e-15);
    // A start outside the bounds is checked as spec text would be.
    let err = load_delta(&["delta.init=50 deg"]).unwrap_err();
    assert!(err.contains("# --set delta.init = 50 deg"), "{err}");
    let err = load_delta(&["delta.int=30 deg"]).unwrap_err();
    assert!(err.contains("did you mean `delta.init`?"), "{err}");
}

#[test]
fn a_data_source_is_replaced_whole() {
    // The same record under another name: the rows term reads it as before.
    let m =
        load(&[r#"obs=csv("../data/exp73_twin.csv", columns = [t, x_front, x_rear], key = [t])"#])
            .unwrap();
    assert!(m.losses.iter().any(|t| t.name == "data"));
    // A file that does not exist is refused where a term reads it, by its new name: the
    // source was replaced.
    let err =
        load(&[r#"obs=csv("other.csv", columns = [t, x_front, x_rear], key = [t])"#]).unwrap_err();
    assert!(
        err.contains("data file other.csv of `obs` does not exist"),
        "{err}"
    );
    let err = load(&["obs=3"]).unwrap_err();
    assert!(err.contains("expected a data source for `obs`"), "{err}");
}
