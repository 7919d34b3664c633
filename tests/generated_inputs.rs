//! Generated inputs (issue 9): the shipped scenarios mutated (numbers replaced by extremes,
//! lines deleted, duplicated or swapped, the text truncated, bytes flipped) never panic the
//! loader; a refused scenario names its place (`file:line:column: field`); an accepted one
//! builds its world and its test episode. (The first part of issue 9: scripts, saves and task
//! folders are still to come.)

use lpt::scenario::Scenario;
use lpt::world::World;
use proptest::prelude::*;

const SHIPPED: [(&str, &str); 3] = [
    ("paper.toml", include_str!("../scenarios/paper.toml")),
    ("paper-strict.toml", include_str!("../scenarios/paper-strict.toml")),
    ("quick.toml", include_str!("../scenarios/quick.toml")),
];

const EXTREMES: [&str; 12] = [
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

/// Byte ranges of the number literals of `text`.
fn numbers(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts =
            b[i].is_ascii_digit() && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_'));
        if starts {
            let s = if i > 0 && b[i - 1] == b'-' { i - 1 } else { i };
            let mut j = i;
            while j < b.len() && (b[j].is_ascii_digit() || b"._eE+-".contains(&b[j])) {
                j += 1;
            }
            out.push((s, j));
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

#[derive(Debug, Clone)]
enum Mutation {
    Number { which: usize, value: usize },
    DeleteLine(usize),
    DuplicateLine(usize),
    SwapLines(usize, usize),
    Truncate(usize),
    FlipByte(usize, u8),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        4 => (any::<usize>(), 0..EXTREMES.len()).prop_map(|(which, value)| Mutation::Number { which, value }),
        1 => any::<usize>().prop_map(Mutation::DeleteLine),
        1 => any::<usize>().prop_map(Mutation::DuplicateLine),
        1 => (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
        1 => any::<usize>().prop_map(Mutation::Truncate),
        1 => (any::<usize>(), any::<u8>()).prop_map(|(i, x)| Mutation::FlipByte(i, x)),
    ]
}

fn apply(text: &str, m: &Mutation) -> Vec<u8> {
    let lines: Vec<&str> = text.split_inclusive('\n').collect();
    match *m {
        Mutation::Number { which, value } => {
            let nums = numbers(text);
            let Some(&(s, e)) = nums.get(which % nums.len().max(1)) else { return text.as_bytes().to_vec() };
            format!("{}{}{}", &text[..s], EXTREMES[value], &text[e..]).into_bytes()
        }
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

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn mutated_scenarios_never_panic_and_errors_name_the_place(
        file in 0..SHIPPED.len(), m1 in mutation(), m2 in proptest::option::of(mutation())
    ) {
        let (name, text) = SHIPPED[file];
        let mut bytes = apply(text, &m1);
        if let (Some(m2), Ok(t)) = (&m2, std::str::from_utf8(&bytes))
            && !t.is_empty()
        {
            bytes = apply(t, m2);
        }
        let Ok(text) = String::from_utf8(bytes) else { return Ok(()) };
        match Scenario::from_toml_str(&text, name) {
            Err(e) => {
                let msg = e.to_string();
                let rest = msg.strip_prefix(&format!("{name}:")).unwrap_or("");
                let loc: Vec<&str> = rest.splitn(3, ':').collect();
                prop_assert!(loc.len() == 3 && loc[0].parse::<usize>().is_ok() && loc[1].parse::<usize>().is_ok(),
                    "not located: {msg}");
                prop_assert!(msg.contains("field `"), "no field: {msg}");
            }
            Ok(s) => {
                // A valid scenario builds its world and its test episode.
                let w = World::new(s).map_err(|e| TestCaseError::fail(format!("World::new: {e}")))?;
                prop_assert!(w.episode(w.evaluation_spec()).is_ok());
            }
        }
    }
}
