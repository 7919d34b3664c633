//! The `:` command line: a one-line editor with a cursor (left/right, home/end, backspace,
//! delete, Ctrl-U), history of the lines entered (up/down) and Tab completion of the word
//! under the cursor from the words the application offers (command words, methods,
//! controllers, sections). Pure state: the event loop feeds it keys, the status bar draws it.

use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};

/// Lines kept in the history (the oldest go first).
pub const HISTORY_MAX: usize = 100;

/// The line being typed.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LineEditor {
    text: Vec<char>,
    /// Cursor position, in characters (0..=len).
    cursor: usize,
    /// Position in the history while browsing it (`None`: the line being typed), and that
    /// line, kept while browsing.
    browsing: Option<usize>,
    draft: Vec<char>,
    /// What the last Tab found when it was ambiguous (shown beside the line).
    pub candidates: Vec<String>,
}

/// What a key did to the line.
#[derive(Clone, Debug, PartialEq)]
pub enum Edit {
    /// Still typing.
    Typing,
    /// Enter: run this line.
    Submit(String),
    /// Esc or Ctrl-C: the line is dropped.
    Cancel,
}

impl LineEditor {
    /// The text typed so far.
    pub fn text(&self) -> String {
        self.text.iter().collect()
    }

    /// The cursor, in characters from the start.
    pub fn cursor(&self) -> usize {
        self.cursor
    }

    fn set(&mut self, text: &[char]) {
        self.text = text.to_vec();
        self.cursor = self.text.len();
    }

    /// Apply a key; `history` is the lines entered before (oldest first), `words` the
    /// completions offered.
    pub fn key(&mut self, key: &KeyEvent, history: &[String], words: &[String]) -> Edit {
        let ctrl = key.modifiers.contains(KeyModifiers::CONTROL);
        if key.code != KeyCode::Tab {
            self.candidates.clear();
        }
        match key.code {
            KeyCode::Enter => return Edit::Submit(self.text()),
            KeyCode::Esc => return Edit::Cancel,
            KeyCode::Char('c') if ctrl => return Edit::Cancel,
            KeyCode::Char('u') if ctrl => {
                self.text.drain(..self.cursor);
                self.cursor = 0;
            }
            KeyCode::Char('a') if ctrl => self.cursor = 0,
            KeyCode::Char('e') if ctrl => self.cursor = self.text.len(),
            KeyCode::Char(c) if !ctrl => {
                self.text.insert(self.cursor, c);
                self.cursor += 1;
            }
            KeyCode::Backspace if self.cursor > 0 => {
                self.cursor -= 1;
                self.text.remove(self.cursor);
            }
            KeyCode::Delete if self.cursor < self.text.len() => {
                self.text.remove(self.cursor);
            }
            KeyCode::Left => self.cursor = self.cursor.saturating_sub(1),
            KeyCode::Right => self.cursor = (self.cursor + 1).min(self.text.len()),
            KeyCode::Home => self.cursor = 0,
            KeyCode::End => self.cursor = self.text.len(),
            KeyCode::Up if !history.is_empty() => {
                let i = match self.browsing {
                    None => {
                        self.draft = self.text.clone();
                        history.len() - 1
                    }
                    Some(i) => i.saturating_sub(1),
                };
                self.browsing = Some(i);
                let line: Vec<char> = history[i].chars().collect();
                self.set(&line);
            }
            KeyCode::Down => match self.browsing {
                Some(i) if i + 1 < history.len() => {
                    self.browsing = Some(i + 1);
                    let line: Vec<char> = history[i + 1].chars().collect();
                    self.set(&line);
                }
                Some(_) => {
                    self.browsing = None;
                    let draft = std::mem::take(&mut self.draft);
                    self.set(&draft);
                }
                None => {}
            },
            KeyCode::Tab => self.complete(words),
            _ => {}
        }
        Edit::Typing
    }

    /// Complete the word before the cursor to the longest prefix all matching `words` share
    /// (a unique match gets a blank after it); keep the matches when ambiguous.
    fn complete(&mut self, words: &[String]) {
        let start = self.text[..self.cursor].iter().rposition(|c| c.is_whitespace()).map_or(0, |i| i + 1);
        let prefix: String = self.text[start..self.cursor].iter().collect();
        let mut matches: Vec<&String> = words.iter().filter(|w| w.starts_with(&prefix)).collect();
        matches.sort();
        matches.dedup();
        let Some(first) = matches.first() else { return };
        let common: String = matches.iter().fold(first.to_string(), |acc, w| {
            acc.chars().zip(w.chars()).take_while(|(a, b)| a == b).map(|(a, _)| a).collect()
        });
        let mut insert: Vec<char> = common.chars().skip(prefix.chars().count()).collect();
        if matches.len() == 1 {
            insert.push(' ');
        } else {
            self.candidates = matches.into_iter().cloned().collect();
        }
        for (i, c) in insert.into_iter().enumerate() {
            self.text.insert(self.cursor + i, c);
        }
        self.cursor = start + common.chars().count() + usize::from(self.candidates.is_empty());
    }
}

/// Add `line` to `history` (not a blank line, not a repeat of the last), keeping at most
/// [`HISTORY_MAX`].
pub fn remember(history: &mut Vec<String>, line: &str) {
    let line = line.trim();
    if line.is_empty() || history.last().is_some_and(|l| l == line) {
        return;
    }
    history.push(line.to_string());
    if history.len() > HISTORY_MAX {
        history.remove(0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn k(code: KeyCode) -> KeyEvent {
        KeyEvent::new(code, KeyModifiers::NONE)
    }

    fn typed(ed: &mut LineEditor, s: &str) {
        for c in s.chars() {
            ed.key(&k(KeyCode::Char(c)), &[], &[]);
        }
    }

    #[test]
    fn the_cursor_moves_and_edits_in_place() {
        let mut ed = LineEditor::default();
        typed(&mut ed, "lern 2");
        for code in [KeyCode::Home, KeyCode::Right, KeyCode::Right] {
            ed.key(&k(code), &[], &[]);
        }
        typed(&mut ed, "a");
        assert_eq!((ed.text(), ed.cursor()), ("learn 2".to_string(), 3));
        ed.key(&k(KeyCode::End), &[], &[]);
        ed.key(&k(KeyCode::Backspace), &[], &[]);
        typed(&mut ed, "all");
        ed.key(&k(KeyCode::Home), &[], &[]);
        ed.key(&k(KeyCode::Delete), &[], &[]);
        assert_eq!(ed.text(), "earn all");
        ed.key(&KeyEvent::new(KeyCode::Char('e'), KeyModifiers::CONTROL), &[], &[]);
        ed.key(&KeyEvent::new(KeyCode::Char('u'), KeyModifiers::CONTROL), &[], &[]);
        assert_eq!((ed.text(), ed.cursor()), (String::new(), 0));
        assert_eq!(ed.key(&k(KeyCode::Enter), &[], &[]), Edit::Submit(String::new()));
        assert_eq!(ed.key(&KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL), &[], &[]), Edit::Cancel);
    }

    #[test]
    fn history_is_browsed_and_the_draft_comes_back() {
        let mut history = Vec::new();
        for l in ["collect 2", "learn 1", "learn 1", "  ", "evaluate"] {
            remember(&mut history, l);
        }
        assert_eq!(history, ["collect 2", "learn 1", "evaluate"]);
        let mut ed = LineEditor::default();
        typed(&mut ed, "tic");
        ed.key(&k(KeyCode::Up), &history, &[]);
        assert_eq!(ed.text(), "evaluate");
        ed.key(&k(KeyCode::Up), &history, &[]);
        ed.key(&k(KeyCode::Up), &history, &[]);
        ed.key(&k(KeyCode::Up), &history, &[]);
        assert_eq!(ed.text(), "collect 2");
        ed.key(&k(KeyCode::Down), &history, &[]);
        assert_eq!(ed.text(), "learn 1");
        ed.key(&k(KeyCode::Down), &history, &[]);
        ed.key(&k(KeyCode::Down), &history, &[]);
        assert_eq!((ed.text(), ed.cursor()), ("tic".to_string(), 3));
        let mut long = Vec::new();
        for i in 0..HISTORY_MAX + 5 {
            remember(&mut long, &format!("tick {i}"));
        }
        assert_eq!((long.len(), long[0].as_str()), (HISTORY_MAX, "tick 5"));
    }

    #[test]
    fn tab_completes_the_word_under_the_cursor() {
        let words: Vec<String> = ["collect", "controller", "learn", "agem", "agem-me", "mpc"]
            .iter()
            .map(|w| w.to_string())
            .collect();
        let mut ed = LineEditor::default();
        typed(&mut ed, "le");
        ed.key(&k(KeyCode::Tab), &[], &words);
        assert_eq!((ed.text(), ed.cursor()), ("learn ".to_string(), 6));
        let mut ed = LineEditor::default();
        typed(&mut ed, "co");
        ed.key(&k(KeyCode::Tab), &[], &words);
        assert_eq!(ed.text(), "co");
        assert_eq!(ed.candidates, ["collect", "controller"]);
        typed(&mut ed, "n");
        assert!(ed.candidates.is_empty());
        ed.key(&k(KeyCode::Tab), &[], &words);
        assert_eq!(ed.text(), "controller ");
        typed(&mut ed, "ag");
        ed.key(&k(KeyCode::Tab), &[], &words);
        assert_eq!((ed.text(), ed.candidates.len()), ("controller agem".to_string(), 2));
        // Nothing matches: nothing changes.
        typed(&mut ed, "x");
        ed.key(&k(KeyCode::Tab), &[], &words);
        assert_eq!(ed.text(), "controller agemx");
    }
}
