//! The compiled form of the reference spec, as a reviewer reads it: every residual and loss
//! term expanded in network outputs and their derivatives, plain and LaTeX.

use std::path::Path;

use talus::compile::jet_set;
use talus::compile::report::{Format, compile_report};
use talus::expr::Deriv;

fn reference() -> talus::spec::Model {
    let (m, _, _) = talus::spec::load(Path::new("specs/savage_hutter_curved.pinn"))
        .map_err(|e| e.render())
        .expect("the reference spec checks");
    m
}

#[test]
fn savage_hutter_compiles_plain() {
    insta::assert_snapshot!(compile_report(&reference(), Format::Plain));
}

#[test]
fn savage_hutter_compiles_latex() {
    insta::assert_snapshot!(compile_report(&reference(), Format::Latex));
}

#[test]
fn savage_hutter_needs_first_order_jets_only() {
    // The statement of the jet set: zh and u, each {value, d/dx, d/dt}.
    let m = reference();
    let bodies: Vec<_> = m.losses.iter().map(|t| t.body).collect();
    let js = jet_set(&m.graph, &bodies);
    let want: Vec<Deriv> = vec![
        Deriv([0, 0, 0, 0]),
        Deriv([1, 0, 0, 0]),
        Deriv([0, 1, 0, 0]),
    ];
    for out in 0..2 {
        let got: Vec<Deriv> = js.per_output[&out].iter().copied().collect();
        assert_eq!(got, want, "output {}", m.graph.output_names[out]);
    }
    assert_eq!(js.max_order(), 1);
}

#[test]
fn savage_hutter_check_summary() {
    insta::assert_snapshot!(talus::spec::summary::summary(&reference()));
}
