//! The evaluate block: the field whose edges are tracked, held-out rows, snapshot times, and
//! the finite-volume reference solver's roles.

use super::{Checker, Cx, Symbol, What};
use crate::spec::ast::{self, Expr, ExprKind, Name, Object, SValue};
use crate::spec::diag::Diagnostic;
use crate::spec::model::{Evaluation, Reference, ReferenceFriction};

impl<'a> Checker<'a> {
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
        const KEYS: &[&str] = &[
            "bed_angle",
            "initial_height",
            "initial_velocity",
            "earth_pressure",
            "friction_angle",
            "aspect_ratio",
            "friction",
            "cells",
            "cfl",
        ];
        let arg_name = "#reference-argument";
        let arg = self.g.input(arg_name);
        let arg_index = self
            .g
            .input_names
            .iter()
            .position(|n| n == arg_name)
            .expect("just added") as u32;
        let (mut bed, mut h0, mut u0, mut k) = (None, None, None, None);
        let (mut delta, mut eps, mut friction, mut cells, mut cfl) =
            (None, None, ReferenceFriction::Coulomb, 2200usize, None);
        for a in &o.args {
            let Some(key) = &a.key else {
                self.err(
                    Diagnostic::error(a.value.span(), "expected `role = name`")
                        .label("reference settings are named"),
                );
                continue;
            };
            match key.text.as_str() {
                "bed_angle" | "initial_height" | "initial_velocity" | "earth_pressure" => {
                    let SValue::Expr(Expr {
                        kind: ExprKind::Name(f),
                        ..
                    }) = &a.value
                    else {
                        self.err(
                            Diagnostic::error(
                                a.value.span(),
                                "expected the name of a one-argument function",
                            )
                            .label("e.g. zeta"),
                        );
                        continue;
                    };
                    match self.symbols.get(&f.text).copied() {
                        Some((Symbol::Function(ps, _), _)) if ps.len() == 1 => {}
                        _ => {
                            self.err(
                                Diagnostic::error(
                                    f.span,
                                    format!("`{}` is not a function of one argument", f.text),
                                )
                                .label(format!("{} needs f(x)", key.text))
                                .help("define it as e.g. `zeta(x) = ...` and name it here"),
                            );
                            continue;
                        }
                    }
                    let placeholder = Expr {
                        kind: ExprKind::Name(Name {
                            text: arg_name.into(),
                            span: f.span,
                        }),
                        span: f.span,
                    };
                    let locals = [(arg_name.to_string(), arg)];
                    let cx = Cx {
                        what: What::Function,
                        locals: &locals,
                        columns: None,
                        own_points: false,
                        truth: false,
                        integral: None,
                    };
                    let id = self.call(f, std::slice::from_ref(&placeholder), f.span, &cx);
                    match key.text.as_str() {
                        "bed_angle" => bed = Some(id),
                        "initial_height" => h0 = Some(id),
                        "initial_velocity" => u0 = Some(id),
                        _ => k = Some(id),
                    }
                }
                "friction_angle" => delta = self.svalue_number(&a.value, "the friction angle"),
                "aspect_ratio" => eps = self.svalue_number(&a.value, "the aspect ratio"),
                "friction" => {
                    if let Some(w) = self.word(&a.value, &["coulomb", "as_printed"]) {
                        friction = if w == "coulomb" {
                            ReferenceFriction::Coulomb
                        } else {
                            ReferenceFriction::AsPrinted
                        };
                    }
                }
                "cells" => {
                    cells = self
                        .svalue_count(&a.value, "the number of cells")
                        .unwrap_or(2200) as usize
                }
                "cfl" => cfl = self.svalue_number(&a.value, "the CFL number"),
                _ => self.unknown_key(key, "savage_hutter", KEYS),
            }
        }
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
            friction,
            cells,
            cfl,
            span: o.span,
        })
    }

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
        for a in settings {
            let Some(k) = &a.key else { continue };
            match (k.text.as_str(), &a.value) {
                ("edges", SValue::Object(o)) if o.name.text == "edges" => {
                    for arg in &o.args {
                        match (&arg.key, &arg.value) {
                            (
                                None,
                                SValue::Expr(Expr {
                                    kind: ExprKind::Name(n),
                                    ..
                                }),
                            ) => {
                                let cx = Cx::new(What::Body);
                                let id = self.name(n, &cx);
                                // The evaluation samples the field with the engine, too.
                                self.check_jet_order(id, n.span);
                                ev.edge_field = Some(id);
                                ev.edge_field_name = n.text.clone();
                            }
                            (Some(k), v) if k.text == "threshold" => {
                                ev.threshold =
                                    self.svalue_number(v, "the edge threshold").unwrap_or(0.0)
                            }
                            (Some(k), v) if k.text == "grid" => {
                                ev.grid =
                                    self.svalue_count(v, "the edge grid").unwrap_or(0) as usize
                            }
                            (Some(k), _) => self.unknown_key(k, "edges", &["threshold", "grid"]),
                            (None, v) => {
                                self.err(
                                    Diagnostic::error(v.span(), "expected the name of a field")
                                        .label("e.g. edges(h, threshold = 0.025, grid = 1200)"),
                                );
                            }
                        }
                    }
                }
                ("edges", v) => {
                    self.err(
                        Diagnostic::error(
                            v.span(),
                            "expected edges(field, threshold = ..., grid = ...)",
                        )
                        .label("not an edges setting"),
                    );
                }
                ("holdout", SValue::Object(o)) if o.name.text == "rows" => {
                    ev.holdout = self.rows(o)
                }
                ("holdout", v) => {
                    self.err(
                        Diagnostic::error(v.span(), "expected rows(data, column = [...])")
                            .label("not a row selection"),
                    );
                }
                ("snapshots", v) => {
                    ev.snapshots = self.number_list(v, "snapshot times").unwrap_or_default()
                }
                ("reference", SValue::Object(o)) => ev.reference = self.reference(o),
                ("reference", v) => {
                    self.err(
                        Diagnostic::error(v.span(), "expected savage_hutter(bed_angle = ..., ...)")
                            .label("not a reference solver"),
                    );
                }
                _ => self.unknown_key(
                    k,
                    "evaluate",
                    &["edges", "holdout", "snapshots", "reference"],
                ),
            }
        }
        ev
    }
}
