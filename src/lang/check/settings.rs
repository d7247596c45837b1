//! One decoder for keyword settings: `mlp(...)`, `csv(...)`, a phase's entries, the
//! optimisers, the guard, term options, `balance`, the evaluate block, `edges(...)` and the
//! reference solver. Each block declares its keys in a [`Block`] table, with the kind of value
//! each takes and the words its diagnostics use; the decoder walks the written settings in
//! source order and reports what does not fit (a value without a key, an unknown key with a
//! suggestion, a value of the wrong kind) in the block's own words, then hands the block a
//! [`Settings`] to read its values from by key.
//!
//! Settings the table cannot decode on its own (a list of loss terms to look up, a nested
//! object, a function to lower) are [`Kind::Custom`]: the block's code reads them, still in
//! source order with the others, so diagnostics come out in the order of the text.
//!
//! A key written twice is read twice, and the later value decides: no block reports
//! duplicates. What a wrong value leaves behind differs by key ([`OnError`]) and decides which
//! follow-up checks still run, so it is part of each key's declaration.

use std::ops::ControlFlow;

use super::Checker;
use crate::lang::ast::{Arg, Name, SValue, Span};
use crate::lang::diag::{Diagnostic, suggest};

/// The kind of value a key takes, with the words its diagnostics use (`what`, as in
/// "expected a number for {what}").
#[derive(Clone, Copy)]
pub(super) enum Kind {
    /// A finite number.
    Number(&'static str),
    /// A whole number, at least 1.
    Count(&'static str),
    /// A whole number, 0 or more.
    CountOrZero(&'static str),
    /// A whole number of steps, 0 or more (its own message: "... is a whole number of
    /// steps").
    Steps(&'static str),
    /// Numbers: `[a, b]`, `[a; n]`, or one number.
    Numbers(&'static str),
    /// Counts (each at least 1): `[a, b]`, `[a; n]`, or one count.
    Counts(&'static str),
    /// A name or a list of names.
    Names(&'static str),
    /// One of these bare words.
    Word(&'static [&'static str]),
    /// Read by the block's own code (see [`Checker::settings_with`]).
    Custom,
}

/// What a value that was reported as wrong leaves behind.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(super) enum OnError {
    /// The key reads as given but without a value (an earlier value is forgotten).
    Clear,
    /// An earlier value of the key still holds.
    Keep,
    /// The block is abandoned: the settings after it are not read.
    Stop,
}

/// One key of a block.
pub(super) struct Key {
    name: &'static str,
    kind: Kind,
    on_error: OnError,
}

impl Key {
    /// A key whose wrong value clears it.
    pub(super) const fn new(name: &'static str, kind: Kind) -> Key {
        Key {
            name,
            kind,
            on_error: OnError::Clear,
        }
    }

    /// The same key, with an earlier value holding when a later one is wrong.
    pub(super) const fn keep(self) -> Key {
        Key {
            on_error: OnError::Keep,
            ..self
        }
    }

    /// The same key, with a wrong value abandoning the block.
    pub(super) const fn stop(self) -> Key {
        Key {
            on_error: OnError::Stop,
            ..self
        }
    }
}

/// What a value written without a key is.
#[derive(Clone, Copy)]
pub(super) enum Positional {
    /// A mistake, reported with this message and label.
    Error(&'static str, &'static str),
    /// Skipped without a word.
    Ignored,
    /// Read by the block's own code (a file path, an optimiser, a field name).
    Custom,
}

/// A block of keyword settings: its keys and how its mistakes read.
pub(super) struct Block {
    /// How an unknown key names the block: "unknown setting `k` for {of}".
    of: &'static str,
    /// The keys, in the order the "expected one of" help lists them.
    keys: &'static [Key],
    positional: Positional,
    /// Whether the positional values and unknown keys of the whole block are reported
    /// before any value is read.
    keys_first: bool,
    /// Whether an unknown key abandons the block.
    unknown_stops: bool,
}

impl Block {
    /// A block named `of` in its diagnostics, taking `keys` and reading values without a key
    /// as `positional` says; it reads each setting in turn and reads on after a mistake.
    pub(super) const fn new(
        of: &'static str,
        keys: &'static [Key],
        positional: Positional,
    ) -> Block {
        Block {
            of,
            keys,
            positional,
            keys_first: false,
            unknown_stops: false,
        }
    }

    /// The same block, reporting its positional values and unknown keys first.
    pub(super) const fn keys_first(self) -> Block {
        Block {
            keys_first: true,
            ..self
        }
    }

    /// The same block, abandoned at its first unknown key.
    pub(super) const fn unknown_stops(self) -> Block {
        Block {
            unknown_stops: true,
            ..self
        }
    }

    fn index(&self, key: &str) -> usize {
        self.keys
            .iter()
            .position(|k| k.name == key)
            .unwrap_or_else(|| panic!("`{key}` is not a key of {}", self.of))
    }
}

/// A setting handed to a block's own code.
pub(super) enum Entry<'v> {
    /// A value without a key (for [`Positional::Custom`]).
    Positional(&'v SValue),
    /// A [`Kind::Custom`] key and its value.
    Key(&'v Name, &'v SValue),
}

/// A decoded value.
enum Value {
    Number(f64),
    Count(u64),
    Numbers(Vec<f64>),
    Counts(Vec<usize>),
    Names(Vec<Name>),
    Word(&'static str),
}

/// What a key was read as.
#[derive(Default)]
struct Read<'v> {
    /// Whether the key was written (even with a wrong value).
    given: bool,
    /// Its value and where it was written, if it decoded (see [`OnError`]).
    value: Option<(Value, &'v SValue)>,
}

/// The decoded settings of one block, read by key. A key that is not in the block's table,
/// or read as another kind than it was declared, is a bug of the caller and panics.
pub(super) struct Settings<'v> {
    block: &'static Block,
    read: Vec<Read<'v>>,
    /// Known keys that unknown ones were suggested to be.
    suggested: Vec<String>,
    stopped: bool,
}

impl<'v> Settings<'v> {
    /// Whether the key was written, with a right value or not.
    pub(super) fn given(&self, key: &str) -> bool {
        self.read[self.block.index(key)].given
    }

    /// Whether an unknown key was suggested to be this one (so its absence was explained).
    pub(super) fn suggested(&self, key: &str) -> bool {
        self.suggested.iter().any(|k| k == key)
    }

    /// Whether a wrong value or key abandoned the block (see [`OnError::Stop`]).
    pub(super) fn stopped(&self) -> bool {
        self.stopped
    }

    /// The written value of the key, if it decoded.
    pub(super) fn value(&self, key: &str) -> Option<&'v SValue> {
        self.decoded(key).map(|(_, v)| *v)
    }

    /// Where the key's value was written, if it decoded.
    pub(super) fn span(&self, key: &str) -> Option<Span> {
        self.value(key).map(SValue::span)
    }

    pub(super) fn number(&self, key: &str) -> Option<f64> {
        match self.decoded(key)? {
            (Value::Number(x), _) => Some(*x),
            _ => self.wrong_kind(key, "a number"),
        }
    }

    /// A [`Kind::Count`], [`Kind::CountOrZero`] or [`Kind::Steps`] value.
    pub(super) fn count(&self, key: &str) -> Option<u64> {
        match self.decoded(key)? {
            (Value::Count(n), _) => Some(*n),
            _ => self.wrong_kind(key, "a count"),
        }
    }

    pub(super) fn numbers(&self, key: &str) -> Option<Vec<f64>> {
        match self.decoded(key)? {
            (Value::Numbers(xs), _) => Some(xs.clone()),
            _ => self.wrong_kind(key, "numbers"),
        }
    }

    pub(super) fn counts(&self, key: &str) -> Option<Vec<usize>> {
        match self.decoded(key)? {
            (Value::Counts(ns), _) => Some(ns.clone()),
            _ => self.wrong_kind(key, "counts"),
        }
    }

    pub(super) fn names(&self, key: &str) -> Option<Vec<Name>> {
        match self.decoded(key)? {
            (Value::Names(ns), _) => Some(ns.clone()),
            _ => self.wrong_kind(key, "names"),
        }
    }

    pub(super) fn word(&self, key: &str) -> Option<&'static str> {
        match self.decoded(key)? {
            (Value::Word(w), _) => Some(w),
            _ => self.wrong_kind(key, "a word"),
        }
    }

    fn decoded(&self, key: &str) -> Option<&(Value, &'v SValue)> {
        self.read[self.block.index(key)].value.as_ref()
    }

    fn wrong_kind<T>(&self, key: &str, kind: &str) -> Option<T> {
        panic!("`{key}` of {} is not read as {kind}", self.block.of)
    }
}

impl Checker<'_> {
    /// Decodes `args` as `block` declares; the block has no custom settings.
    pub(super) fn settings<'v>(&mut self, block: &'static Block, args: &'v [Arg]) -> Settings<'v> {
        self.settings_with(block, args, |_, _| {
            unreachable!("{} has no custom settings", block.of)
        })
    }

    /// Decodes `args` as `block` declares, handing positional values (for
    /// [`Positional::Custom`]) and [`Kind::Custom`] keys to `custom` in source order. `custom`
    /// breaks to abandon the block, as [`OnError::Stop`] does.
    pub(super) fn settings_with<'v>(
        &mut self,
        block: &'static Block,
        args: &'v [Arg],
        mut custom: impl FnMut(&mut Self, Entry<'v>) -> ControlFlow<()>,
    ) -> Settings<'v> {
        let mut s = Settings {
            block,
            read: block.keys.iter().map(|_| Read::default()).collect(),
            suggested: vec![],
            stopped: false,
        };
        let mut known = vec![];
        for a in args {
            let flow = match &a.key {
                None => match block.positional {
                    Positional::Error(message, label) => {
                        self.err(Diagnostic::error(a.value.span(), message).label(label));
                        ControlFlow::Continue(())
                    }
                    Positional::Ignored => ControlFlow::Continue(()),
                    Positional::Custom => custom(self, Entry::Positional(&a.value)),
                },
                Some(k) => match block.keys.iter().position(|key| key.name == k.text) {
                    None => {
                        s.suggested.extend(self.unknown_key(k, block));
                        if block.unknown_stops {
                            ControlFlow::Break(())
                        } else {
                            ControlFlow::Continue(())
                        }
                    }
                    Some(i) if block.keys_first => {
                        s.read[i].given = true;
                        known.push((i, k, &a.value));
                        ControlFlow::Continue(())
                    }
                    Some(i) => self.read_setting(&mut s, i, k, &a.value, &mut custom),
                },
            };
            if flow.is_break() {
                s.stopped = true;
                return s;
            }
        }
        for (i, k, v) in known {
            if self.read_setting(&mut s, i, k, v, &mut custom).is_break() {
                s.stopped = true;
                break;
            }
        }
        s
    }

    /// Reports an unknown key and returns the known key it was suggested to be.
    fn unknown_key(&mut self, key: &Name, block: &Block) -> Option<String> {
        let known: Vec<&str> = block.keys.iter().map(|k| k.name).collect();
        let mut d = Diagnostic::error(
            key.span,
            format!("unknown setting `{}` for {}", key.text, block.of),
        )
        .label("not a setting here")
        .help(format!("expected one of: {}", known.join(", ")));
        let s = suggest(&key.text, known.iter().copied()).map(str::to_string);
        if let Some(s) = &s {
            d = d.help(format!("did you mean `{s}`?"));
        }
        self.err(d);
        s
    }

    /// Reads the value `v` of the block's `i`-th key `k` into `s`.
    fn read_setting<'v>(
        &mut self,
        s: &mut Settings<'v>,
        i: usize,
        k: &'v Name,
        v: &'v SValue,
        custom: &mut impl FnMut(&mut Self, Entry<'v>) -> ControlFlow<()>,
    ) -> ControlFlow<()> {
        let key = &s.block.keys[i];
        s.read[i].given = true;
        let value = match key.kind {
            Kind::Number(what) => self.svalue_number(v, what).map(Value::Number),
            Kind::Count(what) => self.svalue_count(v, what).map(Value::Count),
            Kind::CountOrZero(what) => self
                .svalue_expr(v, what)
                .and_then(|e| self.setting_count(e, what, true))
                .map(Value::Count),
            Kind::Steps(what) => self.step_count(v, what).map(|(n, _)| Value::Count(n)),
            Kind::Numbers(what) => self.number_list(v, what).map(Value::Numbers),
            Kind::Counts(what) => self.count_list(v, what).map(Value::Counts),
            Kind::Names(what) => self.name_list(v, what).map(Value::Names),
            Kind::Word(allowed) => self.word(v, allowed).map(Value::Word),
            Kind::Custom => return custom(self, Entry::Key(k, v)),
        };
        match (value, key.on_error) {
            (Some(x), _) => s.read[i].value = Some((x, v)),
            (None, OnError::Clear) => s.read[i].value = None,
            (None, OnError::Keep) => {}
            (None, OnError::Stop) => return ControlFlow::Break(()),
        }
        ControlFlow::Continue(())
    }
}
