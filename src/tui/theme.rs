//! The workbench's look: the series palette, colours or none (`NO_COLOR`), glyphs that tell
//! series apart without colour, and text wrapped to a width.

use ratatui::style::{Color, Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, BorderType};

/// Series colours (methods, sections, memory tasks), cycled.
pub(crate) const PALETTE: [Color; 8] = [
    Color::Cyan,
    Color::Yellow,
    Color::Green,
    Color::Magenta,
    Color::LightBlue,
    Color::LightRed,
    Color::LightGreen,
    Color::LightMagenta,
];

/// Colours, or none of them (NO_COLOR).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Theme {
    pub mono: bool,
}

impl Theme {
    /// `c`, or the terminal default in mono.
    pub fn c(self, c: Color) -> Color {
        if self.mono { Color::Reset } else { c }
    }

    /// Foreground style (none in mono).
    pub fn fg(self, c: Color) -> Style {
        if self.mono { Style::new() } else { Style::new().fg(c) }
    }

    /// Colour of series `i`.
    pub fn series(self, i: usize) -> Color {
        self.c(PALETTE[i % PALETTE.len()])
    }

    /// Marker of series `i`: `default` in colour, the glyph `g` in mono.
    pub fn marker(self, default: Marker, g: char) -> Marker {
        if self.mono { Marker::Custom(g) } else { default }
    }

    /// A pane's border block; the focused pane is bold with a double border.
    pub fn pane_block<'a>(self, title: Line<'a>, focused: bool) -> Block<'a> {
        let b = Block::bordered().title(title);
        if focused {
            b.border_type(BorderType::Double)
                .border_style(self.fg(Color::Yellow).add_modifier(Modifier::BOLD))
        } else {
            b.border_style(self.fg(Color::DarkGray))
        }
    }

    /// Emphasis: a colour, or bold in mono.
    pub fn em(self, c: Color) -> Style {
        if self.mono { Style::new().add_modifier(Modifier::BOLD) } else { Style::new().fg(c) }
    }
}

/// Glyph for series `i` in mono (`1`..`9`, then letters).
pub(crate) fn series_glyph(i: usize) -> char {
    const G: &[u8] = b"123456789abcdefghijklmnopqrstuvwxyz";
    G[i % G.len()] as char
}

/// Display width of a text, in terminal columns.
pub(crate) fn cols(s: &str) -> usize {
    Span::raw(s).width()
}

/// `text` in rows of at most `width` columns, broken at blanks, at most `max_rows` rows.
/// When it does not fit, the last row ends with `…` right after a whole word. Only a word
/// wider than a whole row is cut (into row-wide pieces).
pub fn wrap_words(text: &str, width: usize, max_rows: usize) -> Vec<String> {
    let width = width.max(1);
    let mut rows: Vec<String> = Vec::new();
    let mut row = String::new();
    for word in text.split_whitespace() {
        let mut word = word;
        if !row.is_empty() && cols(&row) + 1 + cols(word) <= width {
            row.push(' ');
            row.push_str(word);
            continue;
        }
        if !row.is_empty() {
            rows.push(std::mem::take(&mut row));
        }
        while cols(word) > width {
            let cut = word.char_indices().map(|(i, _)| i).take_while(|&i| cols(&word[..i]) <= width).last();
            let cut = cut.filter(|&i| i > 0).unwrap_or_else(|| word.chars().next().map_or(0, char::len_utf8));
            rows.push(word[..cut].to_string());
            word = &word[cut..];
        }
        row.push_str(word);
    }
    if !row.is_empty() {
        rows.push(row);
    }
    if rows.len() > max_rows {
        rows.truncate(max_rows.max(1));
        let last = rows.last_mut().expect("at least one row");
        // Drop whole words until the ellipsis fits after the last one kept.
        while cols(last) + 1 > width {
            match last.rfind(' ') {
                Some(i) => last.truncate(i),
                None => {
                    last.clear();
                    break;
                }
            }
        }
        last.push('…');
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn words_wrap_at_blanks_and_shorten_after_a_whole_word() {
        let text = "learn 5: only 1 collected task(s) not learned yet (collect more first)";
        let rows = wrap_words(text, 20, 10);
        assert_eq!(rows, ["learn 5: only 1", "collected task(s)", "not learned yet", "(collect more first)"]);
        assert_eq!(wrap_words(text, 20, 2), ["learn 5: only 1", "collected task(s)…"]);
        assert_eq!(wrap_words(text, 17, 2), ["learn 5: only 1", "collected…"]);
        assert_eq!(wrap_words("short", 20, 1), ["short"]);
        assert_eq!(wrap_words("", 20, 3), Vec::<String>::new());
        // Only a word wider than the row is cut.
        assert_eq!(
            wrap_words("a saves/very/long/path.json b", 10, 5),
            ["a", "saves/very", "/long/path", ".json b"]
        );
        assert_eq!(wrap_words("abcdef", 1, 9), ["a", "b", "c", "d", "e", "f"]);
        assert_eq!(wrap_words("abcdef", 1, 2), ["a", "…"]);
        for width in 1..30 {
            for max in 1..5 {
                for row in wrap_words(text, width, max) {
                    assert!(cols(&row) <= width, "{width} {max}: {row}");
                }
            }
        }
    }
}
