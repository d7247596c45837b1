//! The evaluate block: the field whose edges are tracked, held-out rows, snapshot times, and
//! the finite-volume reference solver's roles.
//!
//! The `savage_hutter(...)` roles are the one place where `spec` names a PDE. They are decoded
//! here, not in `fv`, because every path that loads a spec (`spec::load`, `overrides`, a
//! resumed run, a study's identity) must reject a bad reference block with a located
//! diagnostic, and `spec` cannot call into `fv`; moving them means a generic block here and
//! `fv::from_spec` decoding it on each of those paths.

use std::ops::ControlFlow;

use super::settings::{Block, Entry, Key, Kind, Positional};
use super::{Checker, Cx, Symbol, What};
use crate::expr::Id;
use crate::spec::ast::{self, Expr, ExprKind, Name, Object, SValue};
use crate::spec::diag::Diagnostic;
use crate::spec::model::{Evaluation, Reference, ReferenceFriction};

/// The evaluate block; its settings always have a key (the grammar says so).
const EVALUATE: Block = Block::new(
    "evaluate",
    &[
        Key::new("edges", Kind::Custom),
        Key::new("holdout", Kind::Custom),
        Key::new("snapshots", Kind::Numbers("snapshot times")),
        Key::new("reference", Kind::Custom),
    ],
    Positional::Ignored,
);

/// `edges(field, threshold = ..., grid = ...)`: the field is the one value without a key.
const EDGES: Block = Block::new(
    "edges",
    &[
        Key::new("threshold", Kind::Number("the edge threshold")),
        Key::new("grid", Kind::Count("the edge grid")),
    ],
    Positional::Custom,
);

/// `savage_hutter(...)`; the four function roles are custom (a name to look up and lower).
const SAVAGE_HUTTER: Block = Block::new(
    "savage_hutter",
    &[
        Key::new("bed_angle", Kind::Custom),
        Key::new("initial_height", Kind::Custom),
        Key::new("initial_velocity", Kind::Custom),
        Key::new("earth_pressure", Kind::Custom),
        Key::new("friction_angle", Kind::Number("the friction angle")),
        Key::new("aspect_ratio", Kind::Number("the aspect ratio")),
        Key::new("friction", Kind::Word(&["coulomb", "as_printed"])).keep(),
        Key::new("cells", Kind::Count("the number of cells")),
        Key::new("cfl", Kind::Number("the CFL number")),
    ],
    Positional::Error("expected `role = name`", "reference settings are named"),
);

/// The name of the placeholder argument the reference's function roles are lowered with.
const REFERENCE_ARGUMENT: &str = "#reference-argument";

impl Checker<'_> {
    pub(super) fn evaluation(&mut self, settings: &[ast::Arg]) -> Evaluation {
        let mut ev = Evaluation {
            edge_field: None,
            edge_field_name: String::new(),
            threshold: 0.0,
            grid: 0,
            holdout: None,
            snapshots: vec![],
            reference: None,
        };
        let s = self.settings_with(&EVALUATE, settings, |this, entry| {
            let Entry::Key(k, v) = entry else {
                unreachable!("evaluate's keyless values are ignored by the decoder")
            };
            match (k.text.as_str(), v) {
                ("edges", SValue::Object(o)) if o.name.text == "edges" => this.edges(o, &mut ev),
                ("edges", v) => {
                    this.err(
                        Diagnostic::error(
                            v.span(),
                            "expected edges(field, threshold = ..., grid = ...)",
                        )
                        .label("not an edges setting"),
                    );
                }
                ("holdout", SValue::Object(o)) if o.name.text == "rows" => {
                    ev.holdout = this.rows(o)
                }
                ("holdout", v) => {
                    this.err(
                        Diagnostic::error(v.span(), "expected rows(data, column = [...])")
                            .label("not a row selection"),
                    );
                }
                ("reference", SValue::Object(o)) => ev.reference = this.reference(o),
                (_, v) => {
                    this.err(
                        Diagnostic::error(v.span(), "expected savage_hutter(bed_angle = ..., ...)")
                            .label("not a reference solver"),
                    );
                }
            }
            ControlFlow::Continue(())
        });
        if s.given("snapshots") {
            ev.snapshots = s.numbers("snapshots").unwrap_or_default();
        }
        ev
    }

    /// `edges(h, threshold = 0.025, grid = 1200)` into `ev`: the settings it names replace
    /// those of an earlier `edges`.
    fn edges(&mut self, o: &Object, ev: &mut Evaluation) {
        let s = self.settings_with(&EDGES, &o.args, |this, entry| {
            match entry {
                Entry::Positional(SValue::Expr(Expr {
                    kind: ExprKind::Name(n),
                    ..
                })) => {
                    let cx = Cx::new(What::Body);
                    let id = this.name(n, &cx);
                    // The evaluation samples the field with the engine, too.
                    this.check_jet_order(id, n.span);
                    ev.edge_field = Some(id);
                    ev.edge_field_name = n.text.clone();
                }
                Entry::Positional(v) => {
                    this.err(
                        Diagnostic::error(v.span(), "expected the name of a field")
                            .label("e.g. edges(h, threshold = 0.025, grid = 1200)"),
                    );
                }
                Entry::Key(..) => unreachable!("edges has no custom keys"),
            }
            ControlFlow::Continue(())
        });
        if s.given("threshold") {
            ev.threshold = s.number("threshold").unwrap_or(0.0);
        }
        if s.given("grid") {
            ev.grid = s.count("grid").unwrap_or(0) as usize;
        }
    }

    /// `reference = savage_hutter(bed_angle = zeta, initial_height = h0, earth_pressure = k_of,
    /// friction_angle = delta, aspect_ratio = eps, friction = coulomb, cells = 2200)`: which
    /// names of the spec play which role in the finite-volume reference solver. Function roles
    /// name one-argument functions; they are lowered with a placeholder argument.
    fn reference(&mut self, o: &Object) -> Option<Reference> {
        if o.name.text != "savage_hutter" {
            self.err(
                Diagnostic::error(
                    o.name.span,
                    format!("unknown reference solver `{}`", o.name.text),
                )
                .label("expected savage_hutter(...)"),
            );
            return None;
        }
        let arg = self.g.input(REFERENCE_ARGUMENT);
        let arg_index = self
            .g
            .input_names
            .iter()
            .position(|n| n == REFERENCE_ARGUMENT)
            .expect("just added") as u32;
        let (mut bed, mut h0, mut u0, mut k) = (None, None, None, None);
        let s = self.settings_with(&SAVAGE_HUTTER, &o.args, |this, entry| {
            let Entry::Key(key, v) = entry else {
                unreachable!("savage_hutter's keyless values are reported by the decoder")
            };
            if let Some(id) = this.reference_function(key, v, arg) {
                match key.text.as_str() {
                    "bed_angle" => bed = Some(id),
                    "initial_height" => h0 = Some(id),
                    "initial_velocity" => u0 = Some(id),
                    _ => k = Some(id),
                }
            }
            ControlFlow::Continue(())
        });
        let (delta, eps) = (s.number("friction_angle"), s.number("aspect_ratio"));
        let missing: Vec<&str> = [
            ("bed_angle", bed.is_some()),
            ("initial_height", h0.is_some()),
            ("earth_pressure", k.is_some()),
            ("friction_angle", delta.is_some()),
            ("aspect_ratio", eps.is_some()),
        ]
        .iter()
        .filter(|(_, ok)| !ok)
        .map(|(n, _)| *n)
        .collect();
        if !missing.is_empty() {
            self.err(
                Diagnostic::error(
                    o.span,
                    format!("the reference solver needs {}", missing.join(", ")),
                )
                .label("incomplete"),
            );
            return None;
        }
        Some(Reference {
            bed_angle: bed?,
            initial_height: h0?,
            initial_velocity: u0,
            earth_pressure: k?,
            argument: arg_index,
            friction_angle: delta?,
            aspect_ratio: eps?,
            friction: match s.word("friction") {
                Some("as_printed") => ReferenceFriction::AsPrinted,
                _ => ReferenceFriction::Coulomb,
            },
            cells: s.count("cells").map_or(2200, |c| c as usize),
            cfl: s.number("cfl"),
            span: o.span,
        })
    }

    /// A function role of the reference (`bed_angle = zeta`): the named one-argument function,
    /// lowered at the placeholder argument `arg`.
    fn reference_function(&mut self, role: &Name, v: &SValue, arg: Id) -> Option<Id> {
        let SValue::Expr(Expr {
            kind: ExprKind::Name(f),
            ..
        }) = v
        else {
            self.err(
                Diagnostic::error(v.span(), "expected the name of a one-argument function")
                    .label("e.g. zeta"),
            );
            return None;
        };
        match self.symbols.get(&f.text).copied() {
            Some((Symbol::Function(ps, _), _)) if ps.len() == 1 => {}
            _ => {
                self.err(
                    Diagnostic::error(
                        f.span,
                        format!("`{}` is not a function of one argument", f.text),
                    )
                    .label(format!("{} needs f(x)", role.text))
                    .help("define it as e.g. `zeta(x) = ...` and name it here"),
                );
                return None;
            }
        }
        let placeholder = Expr {
            kind: ExprKind::Name(Name {
                text: REFERENCE_ARGUMENT.into(),
                span: f.span,
            }),
            span: f.span,
        };
        let locals = [(REFERENCE_ARGUMENT.to_string(), arg)];
        let cx = Cx::function(&locals);
        Some(self.call(f, std::slice::from_ref(&placeholder), f.span, &cx))
    }
}
