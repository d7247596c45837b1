//! The compiled form of the reference spec, as a reviewer reads it: every residual and loss
//! term expanded in network outputs and their derivatives, plain and LaTeX.

use std::path::Path;

use talus::compile::jets_read;
use talus::compile::report::{Format, compile_report};
use talus::expr::Deriv;

fn reference() -> talus::lang::Model {
    let (m, _, _) = talus::load::load(Path::new("specs/savage_hutter_curved.pinn"))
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
    let js = jets_read(&m.graph, &bodies).unwrap();
    let want: Vec<Deriv> = vec![
        Deriv([0, 0, 0, 0]),
        Deriv([1, 0, 0, 0]),
        Deriv([0, 1, 0, 0]),
    ];
    for out in 0..2 {
        assert_eq!(
            js[&out].comps(),
            want,
            "output {}",
            m.graph.output_names[out]
        );
    }
    assert!(js.values().all(|s| s.max_order() == 1));
}

#[test]
fn savage_hutter_check_summary() {
    insta::assert_snapshot!(talus::lang::summary::summary(&reference()));
}

/// The program the engine runs, read against the spec: every term's sites and the jets
/// each needs come from the compiler, and the data term reads the network at the data's
/// coordinates (explicit sites) rather than at points of its own.
#[test]
fn reference_program_has_the_terms_sites_and_jets_of_the_spec() {
    use talus::compile::Program;
    let m = reference();
    let p = Program::from_model(&m).unwrap();
    assert_eq!(p.terms.len(), m.losses.len());
    assert_eq!(p.net.n_in, m.coords.len());
    for (t, term) in p.terms.iter().zip(&m.losses) {
        assert_eq!(t.name, term.name);
        assert_eq!(t.leaves.len(), t.tape.leaves.len());
        for (slot, leaf) in t.leaves.iter().zip(&t.tape.leaves) {
            let site = &t.sites[slot.site];
            assert_eq!(site.site, leaf.site as usize);
            assert_eq!(site.jets.comps()[slot.comp], leaf.deriv);
            assert_eq!(site.coords.is_some(), site.site != 0);
        }
    }
    let data = p.terms.iter().find(|t| t.name == "data").unwrap();
    assert!(data.sites.iter().all(|s| s.site != 0 && s.coords.is_some()));
    let pde = p.terms.iter().find(|t| t.name == "pde").unwrap();
    assert_eq!(pde.sites.len(), 1);
    assert_eq!(pde.sites[0].jets.max_order(), 1);
}

/// A derivative of higher order than the network computes is a compile error naming the
/// field, not a panic in the engine (the checker refuses such specs first; this is the
/// compiler's own guarantee for a graph built any other way).
#[test]
fn third_derivative_is_a_compile_error() {
    use talus::compile::{CompileError, JetSetError, TermProgram};
    let mut m = reference();
    let d3 = Deriv([3, 0, 0, 0]);
    let id = m.graph.leaf(0, d3, 0);
    let err = TermProgram::for_field(&m, "h_xxx", id).unwrap_err();
    assert_eq!(
        err,
        CompileError::Jets {
            term: "h_xxx".into(),
            source: JetSetError::OrderTooHigh(d3),
        }
    );
    assert_eq!(
        err.to_string(),
        "`h_xxx`: jet component d0d0d0 has derivative order 3; the network computes order 2 at most"
    );
}
