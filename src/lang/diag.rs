//! Diagnostics: errors and warnings a user can cause, as values with spans, rendered like
//! rustc (`--> file.pinn:12:7`, the source line, a caret, a message in words).

use std::fmt::Write;
use std::path::Path;

use super::ast::Span;

/// A source file with its line index.
#[derive(Clone, Debug)]
pub struct Source {
    /// The path as the user gave it (shown in `-->` lines).
    pub path: String,
    /// The text.
    pub text: String,
    line_starts: Vec<usize>,
    /// Where the `--set` overrides appended to the text begin (see `overrides.rs`).
    overrides_from: Option<usize>,
}

/// The line `overrides.rs` puts between a spec's text and the `--set` lines it appends.
pub const OVERRIDES_MARKER: &str = "\n# ---- overrides from the command line ----\n";

impl Source {
    /// Wraps a text.
    pub fn new(path: impl Into<String>, text: impl Into<String>) -> Source {
        let text = text.into();
        let mut line_starts = vec![0];
        line_starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        let overrides_from = text.find(OVERRIDES_MARKER);
        Source {
            path: path.into(),
            text,
            line_starts,
            overrides_from,
        }
    }

    /// 1-based line and column (in characters) of a byte offset.
    pub fn line_col(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.text.len());
        let line = self.line_starts.partition_point(|&s| s <= offset) - 1;
        let start = self.line_starts[line];
        let col = self.text[start..floor_char(&self.text, offset)]
            .chars()
            .count()
            + 1;
        (line + 1, col)
    }

    /// The text of a 1-based line, without its newline.
    pub fn line(&self, line: usize) -> &str {
        let start = self.line_starts[line - 1];
        let end = self
            .line_starts
            .get(line)
            .map(|&e| e - 1)
            .unwrap_or(self.text.len());
        self.text[start..end].trim_end_matches('\r')
    }

    /// `path:line:col` of a byte offset; in a `--set` override, said so (the line is the
    /// one the override is shown as, past the end of the file).
    pub fn location(&self, offset: usize) -> String {
        let (l, c) = self.line_col(offset);
        if self.overrides_from.is_some_and(|at| offset > at) {
            format!("{}:{l}:{c} (a --set of the command line)", self.path)
        } else {
            format!("{}:{l}:{c}", self.path)
        }
    }
}

/// Why a text file could not be read.
#[derive(Debug)]
pub enum ReadError {
    /// The system's reason.
    Io(std::io::Error),
    /// The path names something that is not a regular file (a device, a pipe, a
    /// directory): reading it could block or never end.
    NotAFile {
        /// What it is instead, in words.
        kind: &'static str,
    },
    /// The file is larger than [`MAX_TEXT_BYTES`].
    TooLarge {
        /// Its size in bytes, or the limit plus one if it grew while read.
        bytes: u64,
    },
    /// The file is not UTF-8: the place of its first bad byte, and the byte.
    NotUtf8 {
        /// 1-based line.
        line: usize,
        /// 1-based column (characters).
        col: usize,
        /// The byte.
        byte: u8,
    },
}

impl ReadError {
    /// In words, naming `path` (`spec.pinn:3:14: not UTF-8 text (byte 0xff) ...`), so a
    /// stray Latin-1 character is found without a hex editor.
    pub fn describe(&self, path: &str) -> String {
        match self {
            ReadError::NotUtf8 { line, col, .. } => {
                format!("{path}:{line}:{col}: {}", self.reason())
            }
            _ => format!("cannot read {path}: {}", self.reason()),
        }
    }

    /// What is wrong, without the file's name.
    pub fn reason(&self) -> String {
        match self {
            ReadError::Io(e) => e.to_string(),
            ReadError::NotAFile { kind } => format!("it is {kind}, not a regular file"),
            ReadError::TooLarge { bytes } => format!(
                "it is {} MiB, over the limit of {} MiB for a text input",
                bytes.div_ceil(1 << 20),
                MAX_TEXT_BYTES >> 20
            ),
            ReadError::NotUtf8 { byte, .. } => {
                format!("not UTF-8 text (byte 0x{byte:02x}); save the file as UTF-8")
            }
        }
    }
}

/// The largest spec, CSV or study file read (256 MiB): a CSV of observations is far
/// smaller, and a larger file is a wrong path, not data.
pub const MAX_TEXT_BYTES: u64 = 256 << 20;

/// A text file's contents. Only a regular file of at most [`MAX_TEXT_BYTES`] is read: a
/// device (`/dev/zero`) never ends and a FIFO blocks at open, so both are refused from their
/// metadata before opening; the read itself stops one byte past the limit, for files whose
/// size the metadata does not tell (`/proc`).
pub fn read_text(path: &Path) -> Result<String, ReadError> {
    use std::io::Read;
    let meta = std::fs::metadata(path).map_err(ReadError::Io)?;
    if !meta.is_file() {
        return Err(ReadError::NotAFile {
            kind: file_kind(&meta.file_type()),
        });
    }
    if meta.len() > MAX_TEXT_BYTES {
        return Err(ReadError::TooLarge { bytes: meta.len() });
    }
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(MAX_TEXT_BYTES + 1).read_to_end(&mut bytes))
        .map_err(ReadError::Io)?;
    if bytes.len() as u64 > MAX_TEXT_BYTES {
        return Err(ReadError::TooLarge {
            bytes: bytes.len() as u64,
        });
    }
    String::from_utf8(bytes).map_err(|e| {
        let good = e.utf8_error().valid_up_to();
        let bytes = e.as_bytes();
        let before = String::from_utf8_lossy(&bytes[..good]);
        ReadError::NotUtf8 {
            line: before.matches('\n').count() + 1,
            col: before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1,
            byte: bytes[good],
        }
    })
}

/// A file type in words, for [`ReadError::NotAFile`].
fn file_kind(t: &std::fs::FileType) -> &'static str {
    if t.is_dir() {
        return "a directory";
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_char_device() {
            return "a character device";
        } else if t.is_block_device() {
            return "a block device";
        } else if t.is_fifo() {
            return "a named pipe";
        } else if t.is_socket() {
            return "a socket";
        }
    }
    "a special file"
}

fn floor_char(s: &str, mut i: usize) -> usize {
    while i > 0 && !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// How bad.
#[derive(Copy, Clone, PartialEq, Eq, Debug)]
pub enum Severity {
    /// The spec cannot be used.
    Error,
    /// The spec can be used, but something needs attention.
    Warning,
}

/// One message about one place in a spec.
#[derive(Clone, Debug, PartialEq)]
pub struct Diagnostic {
    /// Error or warning.
    pub severity: Severity,
    /// The headline.
    pub message: String,
    /// The place.
    pub span: Span,
    /// Text under the caret.
    pub label: String,
    /// Further places (e.g. the first definition of a duplicate).
    pub notes: Vec<(Span, String)>,
    /// `= help: ...` lines.
    pub help: Vec<String>,
}

impl Diagnostic {
    /// An error at `span`.
    pub fn error(span: Span, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            severity: Severity::Error,
            message: message.into(),
            span,
            label: String::new(),
            notes: vec![],
            help: vec![],
        }
    }

    /// A warning at `span`.
    pub fn warning(span: Span, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            severity: Severity::Warning,
            ..Diagnostic::error(span, message)
        }
    }

    /// Sets the caret label.
    pub fn label(mut self, text: impl Into<String>) -> Diagnostic {
        self.label = text.into();
        self
    }

    /// Adds a secondary place.
    pub fn note(mut self, span: Span, text: impl Into<String>) -> Diagnostic {
        self.notes.push((span, text.into()));
        self
    }

    /// Adds a help line.
    pub fn help(mut self, text: impl Into<String>) -> Diagnostic {
        self.help.push(text.into());
        self
    }

    /// Whether this is an error.
    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }

    /// Renders the diagnostic against its source, rustc-style.
    pub fn render(&self, src: &Source) -> String {
        let kind = match self.severity {
            Severity::Error => "error",
            Severity::Warning => "warning",
        };
        let (line, _) = src.line_col(self.span.start);
        let mut lines = vec![line];
        lines.extend(self.notes.iter().map(|(s, _)| src.line_col(s.start).0));
        let width = lines.iter().max().map_or(1, |l| l.to_string().len());
        let pad = " ".repeat(width);
        let mut out = String::new();
        let _ = writeln!(out, "{kind}: {}", visible(&self.message));
        let _ = writeln!(out, "{pad}--> {}", src.location(self.span.start));
        let _ = writeln!(out, "{pad} |");
        snippet(&mut out, src, self.span, &self.label, '^', width);
        for (span, text) in &self.notes {
            let _ = writeln!(out, "{pad} |");
            let _ = writeln!(out, "{pad} = note: {}: {text}", src.location(span.start));
            snippet(&mut out, src, *span, "", '-', width);
        }
        for h in &self.help {
            let _ = writeln!(out, "{pad} = help: {}", visible(h));
        }
        out
    }
}

/// `c`, or for a control character its visible symbol (NUL → ␀, CR → ␍, DEL → ␡): a raw one
/// would move the terminal's cursor or vanish. One character for one, so carets stay aligned.
fn visible_char(c: char) -> char {
    match c as u32 {
        n @ 0..=0x1f => char::from_u32(0x2400 + n).unwrap_or('?'),
        0x7f => '\u{2421}',
        _ => c,
    }
}

/// [`visible_char`] over a text (tabs and newlines of messages are kept).
fn visible(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c == '\n' || c == '\t' {
                c
            } else {
                visible_char(c)
            }
        })
        .collect()
}

/// Source lines longer than this are shown as a window around the caret.
const MAX_SHOWN: usize = 100;

fn snippet(out: &mut String, src: &Source, span: Span, label: &str, mark: char, width: usize) {
    let (line, col) = src.line_col(span.start);
    let chars: Vec<char> = src
        .line(line)
        .chars()
        .map(|c| if c == '\t' { ' ' } else { visible_char(c) })
        .collect();
    let pad = " ".repeat(width);
    // Underline to the span's end or the end of this line, at least one caret.
    let (end_line, end_col) = src.line_col(span.end);
    let last = if end_line == line {
        end_col
    } else {
        chars.len() + 1
    };
    let n = last.saturating_sub(col).max(1);
    // The shown part of the line: all of it, or a window that starts a little before the
    // caret, with `...` where it was cut.
    let (first, end) = if chars.len() <= MAX_SHOWN {
        (0, chars.len())
    } else {
        let first = (col - 1)
            .saturating_sub(MAX_SHOWN / 4)
            .min(chars.len() - MAX_SHOWN);
        (first, first + MAX_SHOWN)
    };
    let before = if first > 0 { "..." } else { "" };
    let after = if end < chars.len() { "..." } else { "" };
    let shown: String = chars[first..end].iter().collect();
    let _ = writeln!(out, "{line:>width$} | {before}{shown}{after}");
    let caret_at = col - 1 - first + before.len();
    let n = n.min((end + 1).saturating_sub(col)).max(1);
    let marks: String = std::iter::repeat_n(mark, n).collect();
    let sep = if label.is_empty() { "" } else { " " };
    let label = visible(label);
    let _ = writeln!(out, "{pad} | {}{marks}{sep}{label}", " ".repeat(caret_at));
}

/// Most diagnostics [`render_all`] shows; the rest are counted.
pub const MAX_SHOWN_ERRORS: usize = 100;

/// Renders several diagnostics, errors and warnings in source order (the first
/// [`MAX_SHOWN_ERRORS`] of them), with a closing count.
pub fn render_all(diags: &[Diagnostic], src: &Source) -> String {
    let mut sorted: Vec<&Diagnostic> = diags.iter().collect();
    sorted.sort_by_key(|d| (d.span.start, d.span.end));
    let mut out = String::new();
    for d in sorted.iter().take(MAX_SHOWN_ERRORS) {
        out.push_str(&d.render(src));
        out.push('\n');
    }
    if sorted.len() > MAX_SHOWN_ERRORS {
        let _ = writeln!(
            out,
            "... and {} more not shown\n",
            sorted.len() - MAX_SHOWN_ERRORS
        );
    }
    let errors = diags.iter().filter(|d| d.is_error()).count();
    if errors > 0 {
        let _ = writeln!(
            out,
            "error: {} could not be checked: {errors} error{} found",
            src.path,
            if errors == 1 { "" } else { "s" }
        );
    }
    out
}

/// Edit distance with adjacent transpositions (optimal string alignment), for "did you
/// mean" suggestions: `alpah` is one typo away from `alpha`, not two.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    // d[i][j]: distance between the first i chars of a and the first j chars of b.
    let mut d = vec![vec![0usize; b.len() + 1]; a.len() + 1];
    for (i, row) in d.iter_mut().enumerate() {
        row[0] = i;
    }
    for j in 0..=b.len() {
        d[0][j] = j;
    }
    for i in 1..=a.len() {
        for j in 1..=b.len() {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            let mut v = (d[i - 1][j] + 1)
                .min(d[i][j - 1] + 1)
                .min(d[i - 1][j - 1] + cost);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                v = v.min(d[i - 2][j - 2] + 1);
            }
            d[i][j] = v;
        }
    }
    d[a.len()][b.len()]
}

/// The closest candidate within a small edit distance, if any (never for one-letter names,
/// where every other one-letter name would qualify).
pub fn suggest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    suggest_fitting(name, candidates.into_iter().map(|c| (c, true)))
}

/// [`suggest`] among candidates marked by whether they fit where the name is used (a
/// function of the call's arity, a value where a value is read). Ranked by edit distance
/// (a transposition counts one), then fit, then closeness in length, then name: `uo(x)`
/// suggests the function `u0`, not the output `u`; `tahn` suggests `tanh`, not `tan`.
pub fn suggest_fitting<'a>(
    name: &str,
    candidates: impl IntoIterator<Item = (&'a str, bool)>,
) -> Option<&'a str> {
    let len = name.chars().count();
    let limit = (len / 3).max(1);
    candidates
        .into_iter()
        .map(|(c, fits)| {
            (
                edit_distance(name, c),
                !fits,
                c.chars().count().abs_diff(len),
                c,
            )
        })
        .filter(|&(d, _, _, c)| d <= limit && d < len && c != name)
        .min()
        .map(|(.., c)| c)
}

/// `a`, `a or b`, `a, b or c`: the alternatives a syntax error says it expected (the spec's
/// and the study file's alike).
pub fn one_of<S: AsRef<str>>(alternatives: &[S]) -> String {
    match alternatives {
        [] => String::new(),
        [one] => one.as_ref().to_string(),
        [rest @ .., last] => {
            let rest: Vec<&str> = rest.iter().map(AsRef::as_ref).collect();
            format!("{} or {}", rest.join(", "), last.as_ref())
        }
    }
}
