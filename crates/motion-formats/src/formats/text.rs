//! Byte-level helpers shared by the text formats. Files are read as bytes: mocap
//! exporters write Latin-1 paths into comments, and a reader that insists on UTF-8
//! would reject perfectly good motion.

use crate::error::ParseError;
use std::path::Path;

/// Lines of a file as byte slices, with 1-based numbers, without `\r\n` endings.
pub fn lines(bytes: &[u8]) -> impl Iterator<Item = (usize, &[u8])> {
    bytes.split(|&b| b == b'\n').enumerate().map(|(i, line)| {
        let line = line.strip_suffix(b"\r").unwrap_or(line);
        (i + 1, line)
    })
}

/// Whitespace-separated words of one line.
pub fn words(line: &[u8]) -> impl Iterator<Item = &[u8]> {
    line.split(|b| b.is_ascii_whitespace())
        .filter(|w| !w.is_empty())
}

/// The most characters of a word an error message shows.
const SHOWN_CHARS: usize = 40;

/// A word shown in an error message: control characters escaped and a long word cut
/// (a binary file's first "word" can run to kilobytes and ring the terminal's bell).
pub fn show(word: &[u8]) -> String {
    let text = String::from_utf8_lossy(word);
    let mut shown = String::new();
    for c in text.chars().take(SHOWN_CHARS) {
        match c.is_control() {
            true => shown.extend(c.escape_default()),
            false => shown.push(c),
        }
    }
    if text.chars().count() > SHOWN_CHARS {
        shown.push_str("...");
    }
    shown
}

/// Parses a finite number; NaN and infinities are errors, never silently kept.
pub fn number(word: &[u8], path: &Path, line: usize) -> Result<f64, ParseError> {
    let text = std::str::from_utf8(word).ok();
    match text.and_then(|t| t.parse::<f64>().ok()) {
        Some(v) if v.is_finite() => Ok(v),
        Some(_) => Err(ParseError::new(
            path,
            Some(line),
            format!("value `{}` is not a finite number", show(word)),
        )),
        None => Err(ParseError::new(
            path,
            Some(line),
            format!("expected a number, found `{}`", show(word)),
        )),
    }
}

/// A whitespace tokenizer that remembers the line of every token.
pub struct Tokens<'a> {
    bytes: &'a [u8],
    pos: usize,
    line: usize,
}

impl<'a> Tokens<'a> {
    pub fn new(bytes: &'a [u8]) -> Self {
        Self {
            bytes,
            pos: 0,
            line: 1,
        }
    }

    /// The line the next token (or the end of the file) is on.
    pub fn line(&mut self) -> usize {
        self.skip_space();
        self.line
    }

    /// Byte offset of the next unread byte.
    pub fn position(&self) -> usize {
        self.pos
    }

    fn skip_space(&mut self) {
        while let Some(&b) = self.bytes.get(self.pos) {
            if !b.is_ascii_whitespace() {
                break;
            }
            if b == b'\n' {
                self.line += 1;
            }
            self.pos += 1;
        }
    }

    /// Next token and its line.
    pub fn next_token(&mut self) -> Option<(&'a [u8], usize)> {
        self.skip_space();
        let start = self.pos;
        while let Some(&b) = self.bytes.get(self.pos) {
            if b.is_ascii_whitespace() {
                break;
            }
            self.pos += 1;
        }
        (self.pos > start).then(|| (&self.bytes[start..self.pos], self.line))
    }

    /// The remaining words of the current line (used for names with spaces).
    pub fn rest_of_line(&mut self) -> Vec<&'a [u8]> {
        let end = self.bytes[self.pos..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(self.bytes.len(), |i| self.pos + i);
        let rest = &self.bytes[self.pos..end];
        self.pos = end;
        words(rest).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shown_word_is_cut_and_its_control_characters_escaped() {
        assert_eq!(show(b"Frames:"), "Frames:");
        assert_eq!(show(b"a\x07b\x1b"), "a\\u{7}b\\u{1b}");
        let long = show(&[b'x'; 100]);
        assert_eq!(long, format!("{}...", "x".repeat(SHOWN_CHARS)));
    }
}
