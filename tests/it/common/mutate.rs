//! The input mutator shared by the generated-input tests: one or two mutations of a
//! shipped text file (a scenario, a script, a task folder's files) of the kinds a hand edit or a
//! damaged disk produces: a number replaced by an extreme (1e308, -0, NaN, inf, ...), a line
//! deleted, duplicated or swapped with another, the text truncated, a byte flipped, a word
//! replaced by an unknown name.

use proptest::prelude::*;

pub const EXTREMES: [&str; 12] = [
    "1e308",
    "-1e308",
    "0",
    "-0",
    "nan",
    "inf",
    "-inf",
    "1e-308",
    "4294967296",
    "-1",
    "18446744073709551616",
    "0.0",
];

/// Byte ranges of the tokens of `text`: a byte `starts(b)` not preceded by a letter, digit or
/// `_`, then the bytes that `continues(b)`.
fn tokens(text: &str, starts: fn(u8) -> bool, continues: fn(u8) -> bool) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if starts(b[i]) && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_')) {
            let mut j = i;
            while j < b.len() && continues(b[j]) {
                j += 1;
            }
            out.push((i, j));
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

/// Byte ranges of the number literals of `text` (a `-` right before one included).
pub fn numbers(text: &str) -> Vec<(usize, usize)> {
    let signed =
        |(s, e): (usize, usize)| if s > 0 && text.as_bytes()[s - 1] == b'-' { (s - 1, e) } else { (s, e) };
    tokens(text, |b| b.is_ascii_digit(), |b| b.is_ascii_digit() || b"._eE+-".contains(&b))
        .into_iter()
        .map(signed)
        .collect()
}

/// Byte ranges of the words (letters, `_`, `-` after the first letter) of `text`.
pub fn words(text: &str) -> Vec<(usize, usize)> {
    tokens(text, |b| b.is_ascii_alphabetic(), |b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
}

#[derive(Debug, Clone)]
pub enum Mutation {
    Number { which: usize, value: usize },
    UnknownName(usize),
    DeleteLine(usize),
    DuplicateLine(usize),
    SwapLines(usize, usize),
    Truncate(usize),
    FlipByte(usize, u8),
}

pub fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        4 => (any::<usize>(), 0..EXTREMES.len()).prop_map(|(which, value)| Mutation::Number { which, value }),
        1 => any::<usize>().prop_map(Mutation::UnknownName),
        1 => any::<usize>().prop_map(Mutation::DeleteLine),
        1 => any::<usize>().prop_map(Mutation::DuplicateLine),
        1 => (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
        1 => any::<usize>().prop_map(Mutation::Truncate),
        1 => (any::<usize>(), any::<u8>()).prop_map(|(i, x)| Mutation::FlipByte(i, x)),
    ]
}

fn replace_range(text: &str, ranges: &[(usize, usize)], which: usize, with: &str) -> Vec<u8> {
    match ranges.get(which % ranges.len().max(1)) {
        Some(&(s, e)) => format!("{}{with}{}", &text[..s], &text[e..]).into_bytes(),
        None => text.as_bytes().to_vec(),
    }
}

/// `text` with one mutation applied (the text unchanged when it has nothing to mutate).
pub fn apply(text: &str, m: &Mutation) -> Vec<u8> {
    let lines: Vec<&str> = text.split_inclusive('\n').collect();
    if lines.is_empty() {
        return Vec::new();
    }
    match *m {
        Mutation::Number { which, value } => replace_range(text, &numbers(text), which, EXTREMES[value]),
        Mutation::UnknownName(which) => replace_range(text, &words(text), which, "bogus_name"),
        Mutation::DeleteLine(i) => {
            let i = i % lines.len();
            lines
                .iter()
                .enumerate()
                .filter(|(k, _)| *k != i)
                .map(|(_, l)| *l)
                .collect::<String>()
                .into_bytes()
        }
        Mutation::DuplicateLine(i) => {
            let i = i % lines.len();
            let mut v = lines.clone();
            v.insert(i, lines[i]);
            v.concat().into_bytes()
        }
        Mutation::SwapLines(a, b) => {
            let mut v = lines.clone();
            let n = v.len();
            v.swap(a % n, b % n);
            v.concat().into_bytes()
        }
        Mutation::Truncate(i) => text.as_bytes()[..i % text.len()].to_vec(),
        Mutation::FlipByte(i, x) => {
            let mut v = text.as_bytes().to_vec();
            let i = i % v.len();
            v[i] ^= x.max(1);
            v
        }
    }
}

/// `text` after `first` and, when the result is still UTF-8 and not empty, `second`; `None`
/// when the mutated bytes are not UTF-8 (the loaders read text, so such a file is refused by
/// the read itself).
pub fn apply_two(text: &str, first: &Mutation, second: Option<&Mutation>) -> Option<String> {
    let mut bytes = apply(text, first);
    if let (Some(m2), Ok(t)) = (second, std::str::from_utf8(&bytes))
        && !t.is_empty()
    {
        bytes = apply(t, m2);
    }
    String::from_utf8(bytes).ok()
}
