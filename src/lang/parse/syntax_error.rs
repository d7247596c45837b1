//! Pest's errors turned into diagnostics that say in words what was expected, where, and
//! what the text reads like: the other half of the parser.

use super::grammar::Rule;
use super::{code_chars, is_binary_op};
use crate::lang::ast::Span;
use crate::lang::diag::{Diagnostic, one_of};

// ---------------------------------------------------------------- syntax errors -------------
//
// pest reports the furthest position it reached and the rules and literal tokens it tried
// there. Listed raw, that set names grammar internals and repeats itself (`op_add`, `+`,
// `-`, `*`, ...), so it is grouped into what a user thinks in: an expression, an operator, a
// new item, and the few punctuation marks that could come next.

/// What the parser wanted at the error position, in the words of the message.
#[derive(Default)]
struct Wants {
    /// Literal punctuation and keywords, e.g. `)` or `where`.
    tokens: Vec<String>,
    /// Other constructs, already in words.
    other: Vec<&'static str>,
    name: bool,
    expression: bool,
    operator: bool,
    item: bool,
    end: bool,
}

impl Wants {
    fn add_rule(&mut self, r: Rule) {
        match r {
            r if is_binary_op(r) => self.operator = true,
            Rule::unit => self.operator = true,
            Rule::ident | Rule::ident_list => self.name = true,
            Rule::number
            | Rule::op_neg
            | Rule::op_not
            | Rule::paren
            | Rule::indicator
            | Rule::call
            | Rule::expr => self.expression = true,
            Rule::kw_domain
            | Rule::kw_const
            | Rule::kw_param
            | Rule::kw_network
            | Rule::kw_equation
            | Rule::kw_loss
            | Rule::kw_data
            | Rule::kw_train
            | Rule::kw_evaluate
            | Rule::kw_monitor
            | Rule::monitor
            | Rule::domain
            | Rule::constant
            | Rule::param
            | Rule::network
            | Rule::equation
            | Rule::loss
            | Rule::data_decl
            | Rule::train
            | Rule::evaluate
            | Rule::definition => self.item = true,
            Rule::EOI => self.end = true,
            r => {
                if let Some(d) = describe(r)
                    && !self.other.contains(&d)
                {
                    self.other.push(d);
                }
            }
        }
    }

    fn add_token(&mut self, token: &str) {
        // Lexical details (whitespace, comment and string markers, character ranges, the
        // pieces of numbers) and tokens already covered by a group are left out.
        const COVERED: &[&str] = &[
            "+", "-", "*", "/", "^", "<", "<=", ">", ">=", "==", "!=", "and", "or", "not", "deg",
            "rad", "#", "_", ".", "E", "e", "\"",
        ];
        if token.trim().is_empty()
            || token == "BUILTIN_RULE"
            || token.contains("..")
            || COVERED.contains(&token)
            || ITEM_KEYWORDS.contains(&token)
        {
            return;
        }
        // `x` on its own is the product of a point set with a grid.
        let t = if token == "x" {
            "`x grid(m)`".to_string()
        } else {
            format!("`{token}`")
        };
        if !self.tokens.contains(&t) {
            self.tokens.push(t);
        }
    }

    /// The alternatives in reading order: punctuation first, the broad groups last.
    fn phrases(&self) -> Vec<String> {
        let rank = |t: &str| {
            [
                "`)`", "`]`", "`}`", "`,`", "`;`", "`:`", "`=`", "`->`", "`(`", "`[`", "`{`",
            ]
            .iter()
            .position(|p| *p == t)
            .unwrap_or(usize::MAX)
        };
        let mut tokens: Vec<&String> = self
            .tokens
            .iter()
            .filter(|t| {
                // `(` and `[` open expressions, and `(` after a name would make it a call:
                // both are implied by the groups.
                !((self.expression || self.operator) && (*t == "`(`" || *t == "`[`"))
                    // `,` is listed as part of `, weight`.
                    && !(*t == "`,`" && self.other.contains(&"`, weight`"))
                    && !self.other.iter().any(|o| o == t)
            })
            .collect();
        tokens.sort_by_key(|t| rank(t));
        let mut out: Vec<String> = tokens.into_iter().cloned().collect();
        out.extend(self.other.iter().map(|s| s.to_string()));
        if self.expression {
            out.push("an expression".into());
        } else if self.name && !self.item {
            out.push("a name".into());
        }
        if self.operator {
            out.push("an operator".into());
        }
        if self.item {
            out.push("a new item".into());
        } else if self.end {
            out.push("the end of the file".into());
        }
        out
    }
}

/// What a grammar rule is, in words, for "expected …" messages.
fn describe(r: Rule) -> Option<&'static str> {
    Some(match r {
        Rule::string => "a quoted string",
        Rule::svalue | Rule::svalue_only => "a value",
        Rule::expr_only => "an expression",
        Rule::setting => "a setting `name = value`",
        Rule::sobject => "an object like `name(...)`",
        Rule::slist | Rule::srepeat => "a list `[...]`",
        Rule::phase | Rule::kw_phase => "`phase`",
        Rule::guard | Rule::kw_guard => "`guard`",
        Rule::kw_on => "`on`",
        Rule::kw_where | Rule::gate => "`where`",
        Rule::kw_weight | Rule::weight => "`, weight`",
        Rule::kw_in => "`in`",
        Rule::kw_times => "`times`",
        Rule::kw_grid => "`grid`",
        Rule::kw_time => "`time`",
        Rule::points | Rule::slices | Rule::slice_pts | Rule::rows_grid => {
            "a point set (`interior(n)`, `t = 0 (n)`, `rows(...)`, `times(n) x grid(m)`)"
        }
        Rule::coord_decl => "a coordinate `x in [a, b]`",
        Rule::params => "`(`",
        Rule::slice_at => "a number or a constant",
        _ => return None,
    })
}

/// Whether `s` is exactly one number literal of the grammar.
fn is_number_literal(s: &str) -> bool {
    let b = s.as_bytes();
    let mut i = 0;
    let digits = |i: &mut usize| {
        let s = *i;
        while *i < b.len() && b[*i].is_ascii_digit() {
            *i += 1;
        }
        *i - s
    };
    let int = digits(&mut i);
    let mut frac = 0;
    if i < b.len() && b[i] == b'.' {
        i += 1;
        frac = digits(&mut i);
    }
    if int == 0 && frac == 0 {
        return false;
    }
    if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
        i += 1;
        if i < b.len() && (b[i] == b'+' || b[i] == b'-') {
            i += 1;
        }
        if digits(&mut i) == 0 {
            return false;
        }
    }
    i == b.len()
}

/// The byte length of the token that starts `rest`, for the caret and the "found" text (a
/// study file's syntax errors use it too).
pub(crate) fn token_len(rest: &str) -> usize {
    let Some(first) = rest.chars().next() else {
        return 0;
    };
    let word = |c: char| c.is_alphanumeric() || c == '_';
    if first.is_ascii_digit() || first == '.' && rest[1..].starts_with(|c: char| c.is_ascii_digit())
    {
        // A number with whatever is glued to it (`1.5.2`, `2x`, `1e-3.5`).
        let b = rest.as_bytes();
        let mut i = 0;
        while i < b.len() {
            let c = b[i];
            let sign_of_exponent = (c == b'+' || c == b'-')
                && i > 0
                && (b[i - 1] == b'e' || b[i - 1] == b'E')
                && b.get(i + 1).is_some_and(u8::is_ascii_digit);
            if c.is_ascii_alphanumeric() || c == b'_' || c == b'.' || sign_of_exponent {
                i += 1;
            } else {
                break;
            }
        }
        return i;
    }
    if word(first) {
        return rest.find(|c: char| !word(c)).unwrap_or(rest.len());
    }
    for op in ["<=", ">=", "==", "!=", "->"] {
        if rest.starts_with(op) {
            return 2;
        }
    }
    first.len_utf8()
}

/// The end of the last token before `pos` (skipping whitespace and comments) and that
/// token's trailing operator characters, if any.
fn previous_token(text: &str, pos: usize) -> Option<(usize, &str)> {
    let mut end = pos;
    loop {
        let line_start = text[..end].rfind('\n').map_or(0, |i| i + 1);
        let line = &text[line_start..end];
        // A `#` outside a string starts a comment.
        let mut code_end = line.len();
        let mut in_string = false;
        for (i, c) in line.char_indices() {
            match c {
                '"' => in_string = !in_string,
                '#' if !in_string => {
                    code_end = i;
                    break;
                }
                _ => {}
            }
        }
        let code = line[..code_end].trim_end();
        if !code.is_empty() {
            let op_start = code
                .rfind(|c: char| !"+-*/^<>=!,:(".contains(c))
                .map_or(0, |i| {
                    i + code[i..].chars().next().map_or(1, char::len_utf8)
                });
            return Some((line_start + code.len(), &code[op_start..]));
        }
        if line_start == 0 {
            return None;
        }
        end = line_start - 1;
    }
}

/// How an item is written, for syntax errors inside it.
fn reads_like(r: Rule) -> Option<&'static str> {
    Some(match r {
        Rule::domain | Rule::coord_decl => "a domain reads `domain x in [0, 1], time t in [0, 2]`",
        Rule::constant => "a constant reads `const name = value`",
        Rule::param => "a param reads `param name = initial in [low, high]`",
        Rule::network => {
            "a network reads `network (x, t) -> (u, v): mlp(hidden = [64; 4], activation = tanh)`"
        }
        Rule::definition | Rule::params => {
            "a definition reads `name = expression`, a function `name(a, b) = expression`"
        }
        Rule::equation => "an equation reads `equation name: left side = right side`",
        Rule::data_decl => "a data set reads `data name = csv(\"file.csv\", columns = [t, x])`",
        Rule::loss
        | Rule::points
        | Rule::slice_pts
        | Rule::slices
        | Rule::rows_grid
        | Rule::gate
        | Rule::weight => {
            "a loss term reads `loss name on points [where condition] [, weight w]: body`"
        }
        Rule::train | Rule::phase => {
            "a phase reads `phase name: adam(steps = 1000, lr = 1e-3), window = 1`"
        }
        Rule::guard => "a guard reads `guard monitor >= value, every = 25, retries = 4`",
        Rule::monitor => "a monitor reads `monitor name = max(field) on times(8) x grid(256)`",
        Rule::evaluate => "evaluate reads `evaluate { name = value, ... }`",
        _ => return None,
    })
}

/// The words that start an item (the grammar's `kw_*` item rules).
/// The grammar's `reserved` words: never a name.
const RESERVED: &[&str] = &[
    "domain", "const", "param", "network", "equation", "loss", "train", "evaluate", "phase", "on",
    "where", "weight", "and", "or", "not", "in", "time", "deg", "rad",
];

const ITEM_KEYWORDS: &[&str] = &[
    "domain", "const", "param", "network", "equation", "loss", "data", "train", "evaluate",
    "monitor",
];

/// The name that starts the line of `pos` (unindented), the item's first word.
fn first_word(text: &str, pos: usize) -> Option<&str> {
    let line_start = text[..pos].rfind('\n').map_or(0, |i| i + 1);
    let line = &text[line_start..];
    let end = line
        .find(|c: char| !(c.is_alphanumeric() || c == '_'))
        .unwrap_or(line.len());
    (end > 0).then_some(&line[..end])
}

/// The innermost bracket still open at `pos` (comments and strings skipped).
fn unclosed_bracket(text: &str, pos: usize) -> Option<(char, usize)> {
    let mut stack: Vec<(char, usize)> = Vec::new();
    for (i, c) in code_chars(&text[..pos]) {
        match c {
            '(' | '[' | '{' => stack.push((c, i)),
            ')' | ']' | '}' => {
                let open = match c {
                    ')' => '(',
                    ']' => '[',
                    _ => '{',
                };
                if stack.last().is_some_and(|&(o, _)| o == open) {
                    stack.pop();
                }
            }
            _ => {}
        }
    }
    stack.pop()
}

/// When a parse fails at `pos` inside an `equation` item whose text so far has a `==` and no
/// lone `=`, where that `==` is: `equation e: dt(u) == 0` reads as a comparison, and the parser
/// only notices at the next item, a line later.
fn doubled_equals_in_equation(text: &str, pos: usize) -> Option<usize> {
    let before = &text[..pos];
    let start = before.rmatch_indices("equation").find_map(|(i, _)| {
        let boundary = |c: Option<char>| !c.is_some_and(|c| c.is_alphanumeric() || c == '_');
        (boundary(before[..i].chars().next_back()) && boundary(before[i + 8..].chars().next()))
            .then_some(i)
    })?;
    let colon = start + before[start..].find(':')?;
    let body = &before[colon..];
    let bytes = body.as_bytes();
    let mut doubled = None;
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'=' {
            let prev = i.checked_sub(1).map(|j| bytes[j]);
            if matches!(prev, Some(b'<' | b'>' | b'!')) {
                i += 1;
            } else if bytes.get(i + 1) == Some(&b'=') {
                doubled.get_or_insert(colon + i);
                i += 2;
            } else {
                return None; // a lone `=`: the equation has its separator
            }
        } else {
            i += 1;
        }
    }
    doubled
}

/// pest's error as a diagnostic: where the text went wrong, what was expected there in
/// words, and hints for the mistakes people make.
pub(super) fn syntax_error(text: &str, e: pest::error::Error<Rule>) -> Diagnostic {
    let (pos, wants, context) = expectations(text, &e);
    // Point at the offending token, not at the whitespace before it.
    let pos = pos + (text[pos..].len() - text[pos..].trim_start().len());
    let len = token_len(&text[pos..]);
    if let Some(d) = lexical_error(text, pos, len) {
        return d;
    }
    if let Some(d) = unknown_unit(text, pos) {
        return d;
    }
    let d = expected_found(text, pos, len, &wants);
    with_hints(d, text, pos, &wants, context)
}

/// The error position, what was wanted there, and the item being parsed (for a "reads like"
/// help line).
fn expectations(text: &str, e: &pest::error::Error<Rule>) -> (usize, Wants, Option<Rule>) {
    use pest::error::{ErrorVariant, InputLocation};
    let pos = match e.location {
        InputLocation::Pos(p) => p,
        InputLocation::Span((s, _)) => s,
    }
    .min(text.len());
    let attempts = e.parse_attempts();
    // pest's error position is the furthest place a *rule* was tried; a literal (the `:` of
    // `equation name: ...`) may have been tried further on, and that is where the text went
    // wrong. Inside a lexical rule (the digits of a number) the literals say nothing useful.
    if let Some(a) = &attempts
        && a.max_position > pos
        && a.max_position <= text.len()
    {
        let mut w = Wants::default();
        for t in a.expected_tokens() {
            w.add_token(&t.to_string());
        }
        let rule = a
            .call_stacks
            .iter()
            .find_map(|s| s.deepest.get_rule().copied());
        if !w.tokens.is_empty() {
            return (a.max_position, w, rule);
        }
    }
    let mut wants = Wants::default();
    if let ErrorVariant::ParsingError { positives, .. } = &e.variant {
        for r in positives {
            wants.add_rule(*r);
        }
    }
    if let Some(a) = &attempts
        && a.max_position == pos
    {
        for t in a.expected_tokens() {
            wants.add_token(&t.to_string());
        }
    }
    let context = wants.other.contains(&"`, weight`").then_some(Rule::loss);
    (pos, wants, context)
}

/// Mistakes told by the text itself at `pos`: an unterminated string, a malformed number,
/// `//` for a comment, `==` for an equation's `=`.
fn lexical_error(text: &str, pos: usize, len: usize) -> Option<Diagnostic> {
    let rest = &text[pos..];
    let span = |start: usize, end: usize| Span { start, end };
    if rest.starts_with('"') && !rest[1..].split('\n').next().unwrap_or("").contains('"') {
        return Some(
            Diagnostic::error(span(pos, pos + 1), "unterminated string")
                .label("expected a closing `\"` on this line")
                .help("a string ends with `\"` on the same line, e.g. csv(\"../data/obs.csv\")"),
        );
    }
    let numberish = rest.starts_with(|c: char| c.is_ascii_digit())
        || rest.starts_with('.') && rest[1..].starts_with(|c: char| c.is_ascii_digit());
    if numberish && !is_number_literal(&rest[..len]) {
        return Some(
            Diagnostic::error(
                span(pos, pos + len),
                format!("invalid number `{}`", &rest[..len]),
            )
            .label("expected a number like `3`, `0.25` or `1e-3`")
            .help("a unit needs a space (`29 deg`), and a product needs `*` (`2 * x`)"),
        );
    }
    if rest.starts_with("//") {
        return Some(
            Diagnostic::error(span(pos, pos + 2), "`//` does not start a comment")
                .label("comments start with `#`")
                .help("write `# ...` for a comment to the end of the line"),
        );
    }
    let at = doubled_equals_in_equation(text, pos)?;
    Some(
        Diagnostic::error(span(at, at + 2), "an equation is written with one `=`")
            .label("`==` compares two values")
            .help(
                "write `equation name: lhs = rhs`; `==` belongs in conditions such as `[x == 0]`",
            ),
    )
}

/// `29 degrees`: a number, then a word on the same line, then the error on a later one (the
/// word was read as the start of a definition `degrees = ...`). Said at the word.
fn unknown_unit(text: &str, pos: usize) -> Option<Diagnostic> {
    let line_start = text[..pos].rfind('\n').map_or(0, |i| i + 1);
    if line_start == 0 {
        return None;
    }
    let (end, _) = previous_token(text, line_start - 1)?;
    let before = &text[..end];
    let word_start = before
        .rfind(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .map_or(0, |i| i + 1);
    let word = &before[word_start..];
    let number = before[..word_start].trim_end_matches([' ', '\t']);
    let number_start = number
        .rfind(|c: char| !(c.is_ascii_alphanumeric() || c == '.'))
        .map_or(0, |i| i + 1);
    let unitish = ["deg", "rad"].iter().any(|u| word.starts_with(u));
    if word.is_empty()
        || !unitish
        || number.len() == before[..word_start].len()
        || !is_number_literal(&number[number_start..])
    {
        return None;
    }
    Some(
        Diagnostic::error(
            Span {
                start: word_start,
                end,
            },
            format!("`{word}` is not a unit"),
        )
        .label("after a number")
        .help("the units are `deg` and `rad`: write `29 deg`"),
    )
}

/// "expected A, B or C, found X" at the token of `pos`, labelled.
fn expected_found(text: &str, pos: usize, len: usize, wants: &Wants) -> Diagnostic {
    let rest = &text[pos..];
    let prev = previous_token(text, pos);
    let (found, span) = if rest.is_empty() {
        // At the end of the file, point just after the last token.
        let at = prev.map_or(pos, |(end, _)| end);
        (
            "the end of the file".to_string(),
            Span { start: at, end: at },
        )
    } else {
        (
            format!("`{}`", &rest[..len]),
            Span {
                start: pos,
                end: pos + len,
            },
        )
    };
    let after = match prev {
        Some((_, op)) if wants.expression && !wants.operator && !op.is_empty() => {
            format!(" after `{op}`")
        }
        _ => String::new(),
    };
    let phrases = wants.phrases();
    let msg = match phrases.len() {
        0 => format!("unexpected {found}"),
        _ => format!("expected {}{after}, found {found}", one_of(&phrases)),
    };
    let open_of = |c: &str| match c {
        ")" => Some('('),
        "]" => Some('['),
        "}" => Some('{'),
        _ => None,
    };
    let label = match open_of(&rest[..len]) {
        // A closing bracket with nothing open to close.
        Some(open) if unclosed_bracket(text, pos).is_none_or(|(o, _)| o != open) => {
            format!("this `{}` has no matching `{open}`", &rest[..len])
        }
        _ if wants.expression && !wants.operator => "expected an expression here".to_string(),
        _ => "unexpected here".to_string(),
    };
    Diagnostic::error(span, msg).label(label)
}

/// The notes and help lines: the bracket left open, how the item reads, the keyword a
/// misspelt first word resembles, what starts an item.
fn with_hints(
    mut d: Diagnostic,
    text: &str,
    pos: usize,
    wants: &Wants,
    context: Option<Rule>,
) -> Diagnostic {
    if let Some((open, at)) = unclosed_bracket(text, pos) {
        let close = match open {
            '(' => "`)`",
            '[' => "`]`",
            _ => "`}`",
        };
        if wants.tokens.iter().any(|t| t == close) {
            d = d.note(
                Span {
                    start: at,
                    end: at + 1,
                },
                format!("this `{open}` is not closed"),
            );
        }
    }
    if let Some(h) = context.and_then(reads_like) {
        d = d.help(h);
    }
    // `lose pde on ...` parses `lose` as the start of a definition `lose = ...`: say which
    // keyword it resembles.
    if wants.tokens.iter().any(|t| t == "`=`")
        && let Some(word) = first_word(text, pos)
        && let Some(k) = crate::lang::diag::suggest(word, ITEM_KEYWORDS.iter().copied())
    {
        d = d.help(format!("`{word}` is not a keyword: did you mean `{k}`?"));
    }
    // `const weight = 0.1`: a reserved word where a name goes.
    let token = &text[pos..pos + token_len(&text[pos..])];
    if wants.name && RESERVED.contains(&token) {
        d = d.help(format!(
            "`{token}` is a reserved word of the language; choose another name"
        ));
    }
    if wants.item {
        let words: Vec<String> = ITEM_KEYWORDS.iter().map(|k| format!("`{k}`")).collect();
        d = d.help(format!(
            "an item starts with {}, or `name =` for a definition",
            words.join(", ")
        ));
    }
    d
}

#[cfg(test)]
mod tests {
    use super::RESERVED;

    /// The hint's list is the grammar's `reserved` rule, word for word.
    #[test]
    fn the_reserved_words_are_the_grammars() {
        let g = include_str!("../../../grammar/pinn.pest");
        let start = g.find("reserved   = @{").unwrap();
        let rule = &g[start..start + g[start..].find("~ !ident_char").unwrap()];
        let words: Vec<&str> = rule.split('"').skip(1).step_by(2).collect();
        assert_eq!(words, RESERVED);
    }
}
