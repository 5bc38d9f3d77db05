//! Text for the terminal (issue 18, items 7 and 9): strings that came from a file or the network
//! with their control characters escaped, numbers a user or a file stated in a compact form, and
//! error chains without repeats.
//!
//! A dataset's `source_name`, a player's name, a scenario's description, a file name found by a
//! folder walk or an error message quoting any of them may hold escape sequences (which can
//! recolour, retitle or clear the terminal, or write to the clipboard), a carriage return (which
//! lets a later word overwrite an earlier one: `invalid\rvalid `) or bidirectional overrides
//! (which reorder what is shown). Everything the CLI prints that it did not write itself goes
//! through [`safe`] (one-line values) or [`safe_lines`] (messages that may span lines).

use std::borrow::Cow;
use std::fmt::Write as _;
use std::path::Path;

/// Whether `c` must not reach the terminal raw: C0 controls (including CR, LF and tab), DEL, C1
/// controls, the Unicode bidirectional controls and the line and paragraph separators.
fn is_unsafe(c: char) -> bool {
    matches!(c,
        '\u{0}'..='\u{1f}' | '\u{7f}'..='\u{9f}'
        | '\u{61c}' | '\u{200e}' | '\u{200f}' | '\u{2028}'..='\u{202e}' | '\u{2066}'..='\u{2069}')
}

fn escape(s: &str, keep_newlines: bool) -> Cow<'_, str> {
    let bad = |c: char| is_unsafe(c) && !(keep_newlines && c == '\n');
    if !s.chars().any(bad) {
        return Cow::Borrowed(s);
    }
    let mut out = String::with_capacity(s.len() + 8);
    for c in s.chars() {
        match c {
            c if !bad(c) => out.push(c),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if (c as u32) < 0x80 => {
                let _ = write!(out, "\\x{:02x}", c as u32);
            }
            c => {
                let _ = write!(out, "\\u{{{:x}}}", c as u32);
            }
        }
    }
    Cow::Owned(out)
}

/// `s` for one line of the terminal: every control character escaped (`\n`, `\r`, `\t`, `\x1b`,
/// `\u{9b}`, `\u{202e}`, …). For names, paths and other one-line values from files or the
/// network.
pub fn safe(s: &str) -> Cow<'_, str> {
    escape(s, false)
}

/// Like [`safe`], but line feeds are kept: for messages that span lines (error chains, a
/// scenario's description).
pub fn safe_lines(s: &str) -> Cow<'_, str> {
    escape(s, true)
}

/// A path for one line of the terminal ([`safe`] of its display form).
pub fn path(p: &Path) -> String {
    safe(&p.display().to_string()).into_owned()
}

/// A number as typed or stated: the shortest form that reads back exactly, in scientific
/// notation outside `[1e-4, 1e9)` (so `1e300` is `1e300`, not 301 digits, and `1e-300` is not
/// 300 zeros); `NaN`, `inf`, `-inf` as such.
pub fn num(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 || !v.is_finite() || (1e-4..1e9).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// `v` with `decimals` decimals (as `{v:.decimals$}`), in scientific notation with as many
/// decimals from `1e9` on, so that a huge number stated by a file cannot print hundreds of
/// digits.
pub fn fixed(v: f64, decimals: usize) -> String {
    if v.is_finite() && v.abs() >= 1e9 {
        format!("{v:.decimals$e}")
    } else {
        format!("{v:.decimals$}")
    }
}

/// An error and its causes, `a: b: c` like anyhow's `{:#}`, but a cause whose text the message
/// before it already holds is not repeated (a typed error that names its I/O error in its own
/// message and also returns it as its source printed `… (os error 2): … (os error 2)`); control
/// characters escaped, line feeds kept.
pub fn error(e: &anyhow::Error) -> String {
    let mut out = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !out.contains(&c) {
            out.push_str(": ");
            out.push_str(&c);
        }
    }
    safe_lines(&out).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_characters_are_escaped() {
        assert_eq!(safe("plain name ü ∞"), "plain name ü ∞");
        assert!(matches!(safe("plain"), Cow::Borrowed(_)));
        assert_eq!(safe("a\x1b[2Jb"), "a\\x1b[2Jb");
        assert_eq!(safe("in\rvalid\n\t"), "in\\rvalid\\n\\t");
        assert_eq!(safe("\u{7f}\u{9b}31m"), "\\x7f\\u{9b}31m");
        assert_eq!(safe("abc\u{202e}fed\u{2066}"), "abc\\u{202e}fed\\u{2066}");
        assert_eq!(safe("\u{0}"), "\\x00");
        assert_eq!(safe_lines("one\ntwo\r\x1b"), "one\ntwo\\r\\x1b");
    }

    #[test]
    fn nothing_unsafe_survives() {
        for c in (0u32..0x3000).filter_map(char::from_u32) {
            let s = safe(&c.to_string()).into_owned();
            assert!(!s.chars().any(is_unsafe), "{c:?} -> {s:?}");
        }
    }

    #[test]
    fn numbers_are_compact() {
        assert_eq!(num(1e300), "1e300");
        assert_eq!(num(-1e-300), "-1e-300");
        assert_eq!(num(0.02), "0.02");
        assert_eq!(num(-1.0), "-1");
        assert_eq!(num(0.0), "0");
        assert_eq!(num(f64::NAN), "NaN");
        assert_eq!(num(f64::NEG_INFINITY), "-inf");
        assert_eq!(num(1e12), "1e12");
        assert_eq!(num(123456.5), "123456.5");
        assert_eq!(num(1.5e-7), "1.5e-7");
        assert_eq!(fixed(1.23456, 2), "1.23");
        assert_eq!(fixed(-1e300, 2), "-1.00e300");
        assert_eq!(fixed(1e-300, 3), "0.000");
    }

    #[test]
    fn repeated_causes_are_dropped() {
        #[derive(Debug)]
        struct Wrapped(std::io::Error);
        impl std::fmt::Display for Wrapped {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                write!(f, "x.json: {}", self.0)
            }
        }
        impl std::error::Error for Wrapped {
            fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
                Some(&self.0)
            }
        }
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "gone");
        let e = anyhow::Error::new(Wrapped(io)).context("reading");
        assert_eq!(error(&e), "reading: x.json: gone");
        let plain = anyhow::anyhow!("a\x1b]0;title\x07").context("ctx");
        assert_eq!(error(&plain), "ctx: a\\x1b]0;title\\x07");
    }
}
