//! The spec front end never panics: whatever the text, parsing and checking end in a model
//! or in at least one error whose span lies within the text and renders, and a model
//! compiles to tapes (or says why not) and prints.
//!
//! Property tests feed it random bytes, random printable text, random sequences of the
//! language's own tokens, and random mutations of the reference spec (deleted spans,
//! duplicated lines, swapped tokens, inserted punctuation/keywords/numbers, truncation). The
//! inputs that once crashed it are kept below as plain regression tests.

mod common;

use std::path::{Path, PathBuf};

use proptest::prelude::*;
use talus::lang::Source;
use talus::lang::diag::render_all;
use talus::load::check_source;

fn specs_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("specs")
}

fn reference() -> &'static str {
    static TEXT: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    TEXT.get_or_init(|| {
        std::fs::read_to_string(specs_dir().join("savage_hutter_curved.pinn"))
            .expect("read the reference spec")
    })
}

/// The front end's promise for `text` (`tests/common/promises.rs`), data paths resolved
/// against specs/; whether a model came out.
fn front_end_holds(text: &str) -> bool {
    common::promises::front_end_holds(text, &specs_dir())
}

/// The fuzzers' configuration (`tests/common`): for a longer hunt,
/// `TALUS_FUZZ_SCALE=20 TALUS_FUZZ_SEED=7 cargo test --release --test spec_fuzz` runs twenty
/// times as many cases from another seed.
fn config(cases: u32) -> proptest::test_runner::Config {
    common::fuzz_config(cases, 0x7a15)
}

/// Pieces of the language, for token soups and insertions.
const TOKENS: &[&str] = &[
    "domain",
    "const",
    "network",
    "equation",
    "loss",
    "data",
    "train",
    "evaluate",
    "phase",
    "on",
    "where",
    "weight",
    "in",
    "time",
    "times",
    "grid",
    "x",
    "t",
    "h",
    "u",
    "zh",
    "window",
    "d",
    "dx",
    "dt",
    "dy",
    "dxx",
    "integral",
    "interior",
    "rows",
    "obs",
    "csv",
    "mlp",
    "adam",
    "lbfgs",
    "cosine",
    "sin",
    "max",
    "softplus",
    "and",
    "or",
    "not",
    "deg",
    "rad",
    "pi",
    "(",
    ")",
    "[",
    "]",
    "{",
    "}",
    ",",
    ":",
    ";",
    "=",
    "==",
    "!=",
    "<",
    "<=",
    ">",
    ">=",
    "+",
    "-",
    "*",
    "/",
    "^",
    "->",
    "\"",
    "\"a.csv\"",
    "#",
    "\n",
    "0",
    "1",
    "2.5",
    "1e-3",
    "1e999",
    ".5",
    "14",
    "1.5.2",
    "-0",
    "steps",
    "lr",
    "windows",
    "split",
    "losses",
    "batch",
    "hidden",
];

/// One edit of a text. Positions are taken modulo the number of places (characters, lines,
/// tokens) when applied, so any value is a valid position.
#[derive(Clone, Debug)]
enum Mutation {
    DeleteSpan(usize, usize),
    DuplicateLine(usize),
    SwapTokens(usize, usize),
    Insert(usize, &'static str),
    Truncate(usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), 1usize..40).prop_map(|(i, n)| Mutation::DeleteSpan(i, n)),
        any::<usize>().prop_map(Mutation::DuplicateLine),
        (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::SwapTokens(a, b)),
        (any::<usize>(), proptest::sample::select(TOKENS))
            .prop_map(|(i, t)| Mutation::Insert(i, t)),
        any::<usize>().prop_map(Mutation::Truncate),
    ]
}

/// Byte offsets of the text's character boundaries, end included.
fn boundaries(text: &str) -> Vec<usize> {
    text.char_indices()
        .map(|(i, _)| i)
        .chain([text.len()])
        .collect()
}

/// The byte ranges of the text's tokens: names/numbers, and single other characters.
fn tokens(text: &str) -> Vec<(usize, usize)> {
    let mut out = vec![];
    let mut it = text.char_indices().peekable();
    while let Some((i, c)) = it.next() {
        if c.is_whitespace() {
            continue;
        }
        let mut end = i + c.len_utf8();
        if c.is_alphanumeric() || c == '_' || c == '.' {
            while let Some(&(j, d)) = it.peek() {
                if d.is_alphanumeric() || d == '_' || d == '.' {
                    end = j + d.len_utf8();
                    it.next();
                } else {
                    break;
                }
            }
        }
        out.push((i, end));
    }
    out
}

fn apply(text: &str, m: &Mutation) -> String {
    let b = boundaries(text);
    match m {
        Mutation::DeleteSpan(i, n) => {
            let s = i % b.len();
            let e = (s + n).min(b.len() - 1);
            format!("{}{}", &text[..b[s]], &text[b[e]..])
        }
        Mutation::DuplicateLine(i) => {
            let lines: Vec<&str> = text.split_inclusive('\n').collect();
            if lines.is_empty() {
                return text.to_string();
            }
            let k = i % lines.len();
            let mut out = String::new();
            for (j, l) in lines.iter().enumerate() {
                out.push_str(l);
                if j == k {
                    if !l.ends_with('\n') {
                        out.push('\n');
                    }
                    out.push_str(l);
                }
            }
            out
        }
        Mutation::SwapTokens(a, c) => {
            let ts = tokens(text);
            if ts.len() < 2 {
                return text.to_string();
            }
            let (mut x, mut y) = (ts[a % ts.len()], ts[c % ts.len()]);
            if x.0 > y.0 {
                std::mem::swap(&mut x, &mut y);
            }
            if x == y {
                return text.to_string();
            }
            format!(
                "{}{}{}{}{}",
                &text[..x.0],
                &text[y.0..y.1],
                &text[x.1..y.0],
                &text[x.0..x.1],
                &text[y.1..]
            )
        }
        Mutation::Insert(i, t) => {
            let at = b[i % b.len()];
            format!("{}{t}{}", &text[..at], &text[at..])
        }
        Mutation::Truncate(i) => text[..b[i % b.len()]].to_string(),
    }
}

#[test]
fn the_reference_spec_checks() {
    assert!(front_end_holds(reference()));
}

#[test]
fn random_bytes_never_panic() {
    proptest!(config(500), |(bytes in proptest::collection::vec(any::<u8>(), 0..300))| {
        front_end_holds(&String::from_utf8_lossy(&bytes));
    });
}

#[test]
fn random_printable_text_never_panics() {
    proptest!(config(500), |(text in "[ -~\n\t]{0,300}")| {
        front_end_holds(&text);
    });
}

#[test]
fn token_soups_never_panic() {
    let soup = proptest::collection::vec(
        (
            proptest::sample::select(TOKENS),
            proptest::sample::select(&[" ", "", "\n"][..]),
        ),
        0..80,
    );
    proptest!(config(1000), |(parts in soup)| {
        let text: String = parts.iter().flat_map(|(t, s)| [*t, *s]).collect();
        front_end_holds(&text);
    });
}

#[test]
fn mutations_of_the_reference_spec_never_panic() {
    use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};
    // How far the mutants get: a fuzzer whose inputs all stop at the parser would not test
    // the checker at all.
    static PARSED: AtomicUsize = AtomicUsize::new(0);
    static VALID: AtomicUsize = AtomicUsize::new(0);
    let cases = config(2000).cases;
    let edits = proptest::collection::vec(mutation(), 1..4);
    proptest!(config(2000), |(ms in edits)| {
        let mut text = reference().to_string();
        for m in &ms {
            text = apply(&text, m);
        }
        if talus::lang::parse::parse(&text).is_ok() {
            PARSED.fetch_add(1, Relaxed);
        }
        if front_end_holds(&text) {
            VALID.fetch_add(1, Relaxed);
        }
    });
    let (parsed, valid) = (PARSED.load(Relaxed), VALID.load(Relaxed));
    eprintln!("{cases} mutants: {parsed} parse, {valid} check");
    let cases = cases as usize;
    assert!(
        parsed >= cases / 5,
        "only {parsed} of {cases} mutants parse"
    );
    assert!(valid >= cases / 20, "only {valid} of {cases} mutants check");
    assert!(valid < parsed, "no mutant that parses fails the checker");
}

#[test]
fn the_mutations_do_what_they_say() {
    let t = "a bc\nd\n";
    assert_eq!(apply(t, &Mutation::DeleteSpan(2, 2)), "a \nd\n");
    assert_eq!(apply(t, &Mutation::DuplicateLine(1)), "a bc\nd\nd\n");
    assert_eq!(apply(t, &Mutation::DuplicateLine(3)), "a bc\nd\nd\n");
    assert_eq!(apply(t, &Mutation::SwapTokens(0, 2)), "d bc\na\n");
    assert_eq!(apply(t, &Mutation::Insert(1, "(")), "a( bc\nd\n");
    assert_eq!(apply(t, &Mutation::Truncate(3)), "a b");
    assert_eq!(apply(t, &Mutation::Truncate(8)), "");
}

// ---- regressions: inputs that crashed the front end ------------------------------------

/// Only errors, never a crash: returns the rendered diagnostics.
fn rejected(text: &str) -> String {
    let src = Source::new("r.pinn", text);
    let (model, diags) = check_source(&src, &specs_dir());
    assert!(model.is_none());
    assert!(diags.iter().any(|d| d.is_error()));
    render_all(&diags, &src)
}

const MINIMAL: &str = "domain x in [0, 1], time t in [0, 1]\n\
                       network (x, t) -> (u): mlp(hidden = [4])\n\
                       equation e: dt(u) = dx(u)\n\
                       loss l on interior(10): e^2\n";

/// Ten thousand `(` overflowed the parser's stack (an abort, not even a panic).
#[test]
fn deeply_nested_brackets_are_an_error() {
    let text = format!(
        "{MINIMAL}const c = {}1{}\n",
        "(".repeat(10_000),
        ")".repeat(10_000)
    );
    let out = rejected(&text);
    assert!(out.contains("brackets nested more than 64 deep"), "{out}");
    assert!(out.contains("--> r.pinn:5:75"), "{out}");
}

/// Twenty thousand unary minus signs overflowed the precedence parser.
#[test]
fn long_prefix_chains_are_an_error() {
    let text = format!("{MINIMAL}const c = {}1\n", "-".repeat(20_000));
    let out = rejected(&text);
    assert!(
        out.contains("expression more than 256 operators deep"),
        "{out}"
    );
}

/// A sum of fifty thousand terms is fifty thousand levels deep once left-associated: the
/// checker's recursion (and dropping the tree) overflowed.
#[test]
fn long_sums_are_an_error() {
    let text = format!("{MINIMAL}const c = {}1\n", "1 + ".repeat(50_000));
    let out = rejected(&text);
    assert!(
        out.contains("expression more than 256 operators deep"),
        "{out}"
    );
    // Just below the limit is fine.
    let ok = format!("{MINIMAL}const c = {}1\n", "1 + ".repeat(250));
    assert!(front_end_holds(&ok));
}

/// Each field within the parser's limit, but a chain of them expands to thousands of levels
/// in the checker, which lowers a field's body where it is used.
#[test]
fn long_definition_chains_are_an_error() {
    let mut text = MINIMAL.replace("dx(u)", "dx(u) + f0");
    for i in 0..40 {
        text.push_str(&format!("f{i} = f{} + {}1\n", i + 1, "1 + ".repeat(200)));
    }
    text.push_str("f40 = u\n");
    let out = rejected(&text);
    assert!(
        out.contains("definitions nest more than 1024 levels deep"),
        "{out}"
    );
}

/// A chain of 512 functions, each within every limit, nests deeper than the checker's limit
/// once inlined: the error was found while inlining and dropped with the duplicates
/// inlining re-finds, so `check` said ok and `compile` printed NaN.
#[test]
fn long_function_chains_are_an_error() {
    let mut text = MINIMAL.replace("dx(u)", "dx(u) + f512(x)");
    text.push_str("f0(a) = a\n");
    for i in 1..=512 {
        text.push_str(&format!("f{i}(a) = f{}(a) + 0\n", i - 1));
    }
    let out = rejected(&text);
    assert!(
        out.contains("definitions nest more than 1024 levels deep"),
        "{out}"
    );
    assert!(
        out.contains("-> f512 -> f511 -> f510 -> ... 504 more ... -> f5"),
        "the chain is elided:\n{out}"
    );
    // A chain the checker can expand is fine.
    let mut ok = MINIMAL.replace("dx(u)", "dx(u) + f100(x)");
    ok.push_str("f0(a) = a\n");
    for i in 1..=100 {
        ok.push_str(&format!("f{i}(a) = f{}(a) + 0\n", i - 1));
    }
    assert!(front_end_holds(&ok));
}

/// A recursive function was accepted: the cycle error found while inlining was dropped
/// together with the duplicate errors inlining re-finds.
#[test]
fn recursive_functions_are_an_error() {
    let out = rejected(&format!(
        "{MINIMAL}f(a) = g(a)\ng(a) = 1 + f(a)\nconst c = f(1)\n"
    ));
    assert!(out.contains("function `f` calls itself"), "{out}");
    assert!(out.contains("cycle: f -> g -> f"), "{out}");
    assert_eq!(
        out.matches("calls itself").count(),
        1,
        "one report per cycle:\n{out}"
    );
}

/// Functions that each call the next twice were expanded exponentially often.
#[test]
fn function_chains_expand_once_per_argument() {
    let mut text = MINIMAL.to_string();
    text.push_str("f0(a) = a + 1\n");
    for i in 1..=40 {
        text.push_str(&format!("f{i}(a) = (f{}(a) + f{}(a)) / 2\n", i - 1, i - 1));
    }
    text.push_str("const c = f40(0)\n");
    let start = std::time::Instant::now();
    assert!(front_end_holds(&text));
    assert!(start.elapsed().as_secs() < 5, "took {:?}", start.elapsed());
}

/// Functions that each call the next twice on different arguments really are 2^n nodes:
/// refused from their syntax, at the first function over the limit, before any is built
/// (forty levels never finished before).
#[test]
fn doubling_function_chains_are_refused_before_they_are_built() {
    let mut text = MINIMAL.to_string();
    text.push_str("q0(a) = a + 1\n");
    for i in 1..=40 {
        text.push_str(&format!("q{i}(a) = q{}(q{}(a))\n", i - 1, i - 1));
    }
    text.push_str("const c = q40(0)\n");
    let start = std::time::Instant::now();
    let out = rejected(&text);
    assert!(start.elapsed().as_secs() < 5, "took {:?}", start.elapsed());
    assert!(
        out.contains("function `q15` would expand to about"),
        "{out}"
    );
    assert_eq!(out.matches("would expand").count(), 1, "one report:\n{out}");
}

/// `[4; 1e12]` asked for a trillion-element list: an allocation failure aborts.
#[test]
fn huge_repeat_counts_are_an_error() {
    let text = MINIMAL.replace("hidden = [4]", "hidden = [4; 1e12]");
    let out = rejected(&text);
    assert!(
        out.contains("repeat count 1000000000000 is too large"),
        "{out}"
    );
    assert!(out.contains("--> r.pinn:2:41"), "{out}");
    assert!(out.contains("1 error found"), "no follow-up error:\n{out}");
}

/// `d(u, x, 300)` bumped the jet's per-coordinate order (one byte) past 255, a panic in
/// debug builds and a wrong derivative in release ones; nesting reached the same.
#[test]
fn high_derivative_orders_are_an_error() {
    let out = rejected(&format!("{MINIMAL}a = d(u, x, 300)\n"));
    assert!(out.contains("derivative order 300 is too high"), "{out}");
    let out = rejected(&format!(
        "{MINIMAL}a = d(d(d(d(d(d(u, x, 8), x, 8), x, 8), x, 8), x, 8), x, 8)\n"
    ));
    assert!(out.contains("derivatives nested beyond order 8"), "{out}");
    // Order 2 in a residual is what the engine supports.
    assert!(front_end_holds(&MINIMAL.replace("dx(u)", "d(u, x, 2)")));
}
