//! What the command-line tools show a person on a terminal: text from files made safe to
//! print ([`terminal_safe`]: a scenario's `name` cannot drive the terminal) and an error as
//! one short line ([`error_line`]: its causes joined, line breaks folded, long inputs cut
//! with an ellipsis), never a backtrace.
//!
//! It does not write anything (the tools' `main` prints the line; standard output is
//! [`crate::stdout`]) and does not format tables.

use std::borrow::Cow;
use std::fmt::Write as _;

/// The longest run of non-blank characters an error line shows whole: longer ones (a 100 KB
/// TOML line quoted back, a value pasted by mistake) keep their start and end around an
/// ellipsis. Long enough for any real path.
pub const MAX_WORD_CHARS: usize = 300;

/// The longest error line: a message of many short words is cut in its middle past this.
pub const MAX_LINE_CHARS: usize = 2000;

/// `s` made safe to print on a terminal: control characters (C0, DEL and C1, so also the
/// introducer of every terminal escape sequence) and the bidirectional-text controls are
/// written as Rust escapes (`\u{1b}`, [`char::escape_default`] for the C0 ones), everything
/// else as it is. For names read from files (a scenario's `name`) before the CLI prints
/// them; JSON output needs none of this (serde escapes control characters).
pub fn terminal_safe(s: &str) -> Cow<'_, str> {
    let unsafe_char = |c: char| {
        c.is_control()
            || matches!(c, '\u{200e}' | '\u{200f}' | '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}')
    };
    if !s.chars().any(unsafe_char) {
        return Cow::Borrowed(s);
    }
    let mut out = String::with_capacity(s.len() + 8);
    for c in s.chars() {
        if unsafe_char(c) {
            let _ = write!(out, "{}", c.escape_default());
        } else {
            out.push(c);
        }
    }
    Cow::Owned(out)
}

/// `s` if it has at most `max` characters, else its first and last characters around
/// `…` with the number of characters left out, `max` characters or about in all.
pub fn shorten(s: &str, max: usize) -> Cow<'_, str> {
    let n = s.chars().count();
    if n <= max {
        return Cow::Borrowed(s);
    }
    let head = max * 2 / 3;
    let tail = max.saturating_sub(head + 24);
    let start: String = s.chars().take(head).collect();
    let end: String = s.chars().skip(n - tail).collect();
    Cow::Owned(format!("{start}…[{} chars]…{end}", n - head - tail))
}

/// An error and its causes as one line a terminal shows as it is: the causes outermost
/// first, joined by `: ` (a cause whose text its outer error already shows, as
/// thiserror's `{source}` does, once), line breaks folded into spaces, every word longer
/// than [`MAX_WORD_CHARS`] and the whole line past [`MAX_LINE_CHARS`] cut by [`shorten`],
/// control characters escaped by [`terminal_safe`]. Whatever `RUST_BACKTRACE` says: a
/// backtrace is never part of it.
pub fn error_line(e: &(dyn std::error::Error + 'static)) -> String {
    let mut text = String::new();
    let mut cause = Some(e);
    while let Some(c) = cause {
        let t = c.to_string();
        if !text.contains(&t) {
            if !text.is_empty() {
                text.push_str(": ");
            }
            text.push_str(&t);
        }
        cause = c.source();
    }
    let folded = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join(" ");
    let cut: Vec<Cow<'_, str>> = folded
        .split(' ')
        .map(|w| shorten(w, MAX_WORD_CHARS))
        .collect();
    terminal_safe(&shorten(&cut.join(" "), MAX_LINE_CHARS)).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn terminal_safe_escapes_control_characters_and_keeps_the_rest() {
        assert!(matches!(
            terminal_safe("paper-3 ü 雷达"),
            Cow::Borrowed("paper-3 ü 雷达")
        ));
        assert_eq!(
            terminal_safe("a\u{1b}[2Jb\u{7}\tc\nd\u{9b}e\u{7f}\u{202e}f"),
            "a\\u{1b}[2Jb\\u{7}\\tc\\nd\\u{9b}e\\u{7f}\\u{202e}f"
        );
    }

    #[derive(Debug, thiserror::Error)]
    #[error("reading {0}")]
    struct Outer(String, #[source] std::io::Error);

    #[derive(Debug, thiserror::Error)]
    #[error("config x.toml: {0}")]
    struct Shows(#[source] std::io::Error);

    #[test]
    fn causes_are_joined_once_and_line_breaks_folded() {
        let e = Outer(
            "a.toml".into(),
            std::io::Error::other("line one\n  line two"),
        );
        assert_eq!(error_line(&e), "reading a.toml: line one line two");
        // A source the outer message already shows is not repeated.
        let e = Shows(std::io::Error::other("gone"));
        assert_eq!(error_line(&e), "config x.toml: gone");
    }

    #[test]
    fn a_long_input_is_cut_with_an_ellipsis_keeping_both_ends() {
        let long = format!("`{}`", "x".repeat(100_000));
        let e = Outer(
            format!("unknown field {long}, expected `w1`"),
            std::io::Error::other("z"),
        );
        let line = error_line(&e);
        assert!(
            line.chars().count() < MAX_WORD_CHARS + 100,
            "{}",
            line.len()
        );
        assert!(line.starts_with("reading unknown field `xxx"), "{line}");
        assert!(line.contains('…') && line.contains("chars]"), "{line}");
        assert!(line.ends_with("xx`, expected `w1`: z"), "{line}");
        // Many short words: the line as a whole is cut.
        let e = Outer(vec!["w"; 50_000].join(" "), std::io::Error::other("end"));
        let line = error_line(&e);
        assert!(
            line.chars().count() <= MAX_LINE_CHARS + 30,
            "{}",
            line.len()
        );
        assert!(line.ends_with("w: end"), "{line}");
        // Short messages are untouched.
        assert_eq!(shorten("abc", 3), Cow::Borrowed("abc"));
    }

    #[test]
    fn control_characters_in_a_cause_are_escaped() {
        let e = Outer("name \u{1b}[2J".into(), std::io::Error::other("x"));
        assert_eq!(error_line(&e), "reading name \\u{1b}[2J: x");
    }
}
