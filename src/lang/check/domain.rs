//! The domain and the network: the coordinates (with the time coordinate), their bounds, and
//! the network that maps them to its outputs.

use std::ops::ControlFlow;

use super::settings::{Block, Entry, Key, Kind, Positional};
use super::{Checker, Symbol};
use crate::expr::{MAX_COORDS, MAX_OUTPUTS};
use crate::lang::ast::{self, Expr, ExprKind, Name, Object, SValue, Span};
use crate::lang::diag::Diagnostic;
use crate::lang::model::{Activation, Connections, Coord, Features, Init, NetworkSpec};

/// `mlp(hidden = [128; 6], activation = tanh, features = fourier(32, 2), connections =
/// residual, init = xavier)`.
const MLP: Block = Block::new(
    "mlp",
    &[
        Key::new("hidden", Kind::Counts("a layer width")),
        Key::new(
            "activation",
            Kind::Word(&["tanh", "sin", "softplus", "swish", "gelu"]),
        )
        .keep(),
        Key::new("features", Kind::Custom),
        Key::new(
            "connections",
            Kind::Word(&["plain", "residual", "modified"]),
        )
        .keep(),
        Key::new("init", Kind::Word(&["xavier"])).keep(),
    ],
    Positional::Error(
        "expected `name = value`",
        "mlp settings are named: hidden, activation, features, connections, init",
    ),
);

/// The most Fourier features' rows (each row is two features): far beyond what the
/// literature uses (tens to a few hundred), and a bound on the first layer's size.
const MAX_FOURIER: u64 = 4096;

impl<'a> Checker<'a> {
    pub(super) fn domain(&mut self, decls: &'a [ast::CoordDecl], span: Span) {
        let mut seen = vec![];
        if decls.len() > MAX_COORDS {
            let extra = &decls[MAX_COORDS..];
            let names: Vec<&str> = extra.iter().map(|d| d.name.text.as_str()).collect();
            self.err(
                Diagnostic::error(
                    extra[0].name.span,
                    format!("at most {MAX_COORDS} coordinates are supported"),
                )
                .label(format!("{} more", names.len()))
                .note(span, "in this domain")
                .help(format!(
                    "the engine takes the first {MAX_COORDS}; remove {}",
                    names.join(", ")
                )),
            );
        }
        for (i, d) in decls.iter().take(MAX_COORDS).enumerate() {
            self.unique_in(&mut seen, &d.name, "coordinate");
            if d.is_time {
                if let Some(prev) = self.time {
                    self.err(
                        Diagnostic::error(d.name.span, "two coordinates are marked `time`")
                            .note(decls[prev].name.span, "the first one"),
                    );
                } else {
                    self.time = Some(i);
                }
            }
            // The bounds may use constants, which are declared later: see `domain_bounds`.
            self.coords.push(Coord {
                name: d.name.text.clone(),
                lo: 0.0,
                hi: 1.0,
            });
            self.declare(&d.name, Symbol::Coord(i));
        }
        if self.time.is_none() {
            self.time = self.coords.iter().position(|c| c.name == "t");
        }
        if self.time.is_none() {
            self.time_lookalikes(decls);
        }
    }

    /// Without a time coordinate, a name that reads like time (`tau`, `T`, `t_1`) is a space
    /// coordinate: say so, since the curriculum and the time gates then do nothing.
    fn time_lookalikes(&mut self, decls: &'a [ast::CoordDecl]) {
        for d in decls.iter().take(MAX_COORDS) {
            let n = d.name.text.as_str();
            if matches!(n, "tau" | "T" | "time_") || n.starts_with("t_") {
                self.diags.push(
                    Diagnostic::warning(d.name.span, format!("`{n}` is a space coordinate"))
                        .label("not marked `time`")
                        .help(format!("only `time` marks the time coordinate (a coordinate named `t` is time without it): write `time {n} in [...]` if it is time")),
                );
            }
        }
    }

    pub(super) fn domain_bounds(&mut self, decls: &'a [ast::CoordDecl]) {
        // The bounds are plain numbers: lower them on a scratch graph, so the problem's graph
        // holds only what its terms use (and ids from the scratch graph cannot leak through
        // the inlining memo).
        let graph = std::mem::take(&mut self.g);
        self.domain_bounds_on_scratch(decls);
        self.g = graph;
        self.inlined.clear();
    }

    fn domain_bounds_on_scratch(&mut self, decls: &'a [ast::CoordDecl]) {
        for (i, d) in decls.iter().take(MAX_COORDS).enumerate() {
            let lo = self.setting_number(&d.lo, "a domain bound");
            let hi = self.setting_number(&d.hi, "a domain bound");
            let (Some(lo), Some(hi)) = (lo, hi) else {
                continue;
            };
            if !(lo < hi) {
                self.err(
                    Diagnostic::error(
                        d.lo.span.to(d.hi.span),
                        format!("empty interval for `{}`", d.name.text),
                    )
                    .label(format!("lower bound {lo} is not below upper bound {hi}")),
                );
                continue;
            }
            self.coords[i].lo = lo;
            self.coords[i].hi = hi;
        }
    }

    pub(super) fn network_names(&mut self, inputs: &'a [Name], outputs: &'a [Name], span: Span) {
        let coord_names: Vec<&str> = self.coords.iter().map(|c| c.name.as_str()).collect();
        let input_names: Vec<&str> = inputs.iter().map(|n| n.text.as_str()).collect();
        if input_names != coord_names {
            let sp = inputs[0].span.to(inputs[inputs.len() - 1].span);
            self.err(
                Diagnostic::error(
                    sp,
                    "the network's inputs must be the domain's coordinates, in order",
                )
                .label(format!("expected ({})", coord_names.join(", ")))
                .note(span, "in this network"),
            );
        }
        if outputs.len() > MAX_OUTPUTS {
            let extra = &outputs[MAX_OUTPUTS..];
            self.err(
                Diagnostic::error(
                    extra[0].span.to(extra[extra.len() - 1].span),
                    format!("at most {MAX_OUTPUTS} network outputs are supported"),
                )
                .label(format!("{} more", extra.len()))
                .note(span, "in this network"),
            );
            return;
        }
        let mut seen = vec![];
        for (j, o) in outputs.iter().enumerate() {
            self.unique_in(&mut seen, o, "network output");
            self.outputs.push(o.text.clone());
            self.declare(o, Symbol::Output(j));
        }
    }

    pub(super) fn network_arch(&mut self, inputs: &[Name], arch: &Object) -> Option<NetworkSpec> {
        if arch.name.text != "mlp" {
            self.err(
                Diagnostic::error(
                    arch.name.span,
                    format!("unknown network kind `{}`", arch.name.text),
                )
                .label("expected `mlp(...)`"),
            );
            return None;
        }
        let mut features = Features::Plain;
        let s = self.settings_with(&MLP, &arch.args, |this, entry| {
            let Entry::Key(_, v) = entry else {
                unreachable!("mlp's keyless values are reported by the decoder")
            };
            if let Some(f) = this.features(v) {
                features = f;
            }
            ControlFlow::Continue(())
        });
        let connections = match s.word("connections") {
            Some("residual") => Connections::Residual,
            Some("modified") => Connections::Modified,
            _ => Connections::Plain,
        };
        let activation = match s.word("activation") {
            Some("sin") => Activation::Sin,
            Some("softplus") => Activation::Softplus,
            Some("swish") => Activation::Swish,
            Some("gelu") => Activation::Gelu,
            _ => Activation::Tanh,
        };
        let Some(hidden) = s.counts("hidden") else {
            // A `hidden` that is given but wrong has been reported already.
            if s.given("hidden") {
                return None;
            }
            self.err(
                Diagnostic::error(arch.span, "the network has no `hidden` layers")
                    .label("add e.g. hidden = [128; 6]"),
            );
            return None;
        };
        if hidden.is_empty() {
            let at = s.span("hidden").unwrap_or(arch.span);
            self.err(
                Diagnostic::error(at, "the network needs at least one hidden layer")
                    .label("no layers: the network would be a linear map of the coordinates")
                    .help("e.g. hidden = [128; 6]"),
            );
            return None;
        }
        if connections != Connections::Plain && hidden.iter().any(|&w| w != hidden[0]) {
            let at = s.span("hidden").unwrap_or(arch.span);
            self.err(
                Diagnostic::error(
                    at,
                    format!(
                        "{} connections need hidden layers of one width",
                        connections.word()
                    ),
                )
                .label(format!("widths {hidden:?}"))
                .note(s.span("connections").unwrap_or(arch.span), "asked for here")
                .help(format!("e.g. hidden = [{}; {}]", hidden[0], hidden.len())),
            );
            return None;
        }
        Some(NetworkSpec {
            inputs: (0..inputs.len().min(self.coords.len())).collect(),
            outputs: self.outputs.clone(),
            hidden,
            activation,
            features,
            connections,
            init: Init::Xavier,
        })
    }

    /// `features = fourier(count, scale)`: `count` rows of frequencies (a whole number from 1
    /// to [`MAX_FOURIER`]) of standard deviation `scale` > 0; or `features = plain`, the
    /// default written out (so that a `--set` can switch a spec's features off).
    fn features(&mut self, v: &SValue) -> Option<Features> {
        let args: Option<Vec<&Expr>> = match v {
            SValue::Expr(Expr {
                kind: ExprKind::Name(n),
                ..
            }) if n.text == "plain" => return Some(Features::Plain),
            SValue::Expr(Expr {
                kind: ExprKind::Call(f, args),
                ..
            }) if f.text == "fourier" => Some(args.iter().collect()),
            SValue::Object(o) if o.name.text == "fourier" => (o.args.iter())
                .map(|a| match (&a.key, &a.value) {
                    (None, SValue::Expr(e)) => Some(e),
                    _ => None,
                })
                .collect(),
            _ => None,
        };
        let usage = "e.g. features = fourier(32, 2): 32 random frequencies of standard deviation 2";
        let Some(args) = args.filter(|a| a.len() == 2) else {
            self.err(
                Diagnostic::error(v.span(), "features are `fourier(count, scale)` or `plain`")
                    .label("not fourier(count, scale) or plain")
                    .help(usage),
            );
            return None;
        };
        let count = self.setting_number(args[0], "the number of frequencies")?;
        let scale = self.setting_number(args[1], "the frequencies' scale")?;
        if !(count >= 1.0 && count.fract() == 0.0 && count <= MAX_FOURIER as f64) {
            self.err(
                Diagnostic::error(
                    args[0].span,
                    format!(
                        "the number of frequencies must be a whole number from 1 to {MAX_FOURIER}"
                    ),
                )
                .label(format!("{count}"))
                .help(usage),
            );
            return None;
        }
        if !(scale > 0.0 && scale.is_finite()) {
            self.err(
                Diagnostic::error(
                    args[1].span,
                    "the frequencies' scale must be a positive number",
                )
                .label(format!("{scale}"))
                .help(usage),
            );
            return None;
        }
        Some(Features::Fourier {
            count: count as usize,
            scale,
        })
    }
}
