//! Generated scripts: the shipped scripts (`scenarios/*.lpt`, `tests/scripts/*.lpt`)
//! mutated by [`crate::common::mutate`]. Parsing never panics; a refusal names the line, the column and
//! the command (`SCRIPT:LINE:COLUMN: WORD: ...`, `usage: WORD ...` or `unknown command`) and is
//! the refusal of that line alone. A script that parses round-trips through `Display`, and runs
//! on a tiny scenario (every line, going on after a failure) without a panic; a command that
//! fails is named by its line and word. Seeds are fixed, so every run tries the same cases.

use lpt_workbench::{Command, Script, ScriptFailure};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;

use crate::common::mutate::{apply_two, mutation};
use crate::common::scripts::run_tiny_every_line;

const SHIPPED: [(&str, &str); 2] = [
    ("paper.lpt", include_str!("../../scenarios/paper.lpt")),
    ("quick.lpt", include_str!("../scripts/quick.lpt")),
];

fn config(cases: u32, seed: u64) -> ProptestConfig {
    ProptestConfig {
        cases,
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(seed),
        ..ProptestConfig::default()
    }
}

/// A shipped script's name and its text after one or two mutations (`None`: not UTF-8).
fn mutated_script() -> impl Strategy<Value = (&'static str, Option<String>)> {
    (0..SHIPPED.len(), mutation(), proptest::option::of(mutation())).prop_map(|(file, m1, m2)| {
        let (name, text) = SHIPPED[file];
        (name, apply_two(text, &m1, m2.as_ref()))
    })
}

/// The first word of a line (before any comment).
fn first_word(line: &str) -> &str {
    line.split('#').next().unwrap_or("").split_whitespace().next().unwrap_or("")
}

proptest! {
    #![proptest_config(config(4000, 9))]

    #[test]
    fn mutated_scripts_parse_or_name_the_line_and_command((name, text) in mutated_script()) {
        let Some(text) = text else { return Ok(()) };
        match Script::parse(name, &text) {
            Err(ScriptFailure::Parse { error, .. }) => {
                let body = text.strip_prefix('\u{feff}').unwrap_or(&text);
                let line = body.lines().nth(error.line - 1).expect("the line exists");
                // The line alone is refused the same way: the number points at it.
                prop_assert_eq!(Command::parse_located(line), Err((error.column, error.message.clone())));
                prop_assert!(error.column >= 1 && error.column <= line.chars().count() + 1, "{:?}", error);
                let word = first_word(line);
                let m = &error.message;
                prop_assert!(
                    m.starts_with(&format!("{word}: ")) || m.starts_with(&format!("usage: {word}"))
                        || m.starts_with("unknown command `"),
                    "line {} `{}`: {}", error.line, line, m
                );
                let shown = ScriptFailure::Parse { name: name.into(), error: error.clone() }.to_string();
                prop_assert!(shown.starts_with(&format!("{name}:{}:{}: ", error.line, error.column)), "{}", shown);
            }
            Err(other) => prop_assert!(false, "not a parse failure: {other}"),
            Ok(script) => {
                for (_, c) in &script.commands {
                    prop_assert_eq!(Command::parse(&c.to_string()), Ok(Some(c.clone())));
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(config(500, 11))]

    #[test]
    fn mutated_scripts_that_parse_run_or_name_the_failing_command((name, text) in mutated_script()) {
        let Some(Ok(script)) = text.map(|t| Script::parse(name, &t)) else { return Ok(()) };
        let dir = std::env::temp_dir().join(format!("lpt-gen-scripts-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let commands = script.commands.clone();
        for failure in run_tiny_every_line(script, &dir) {
            let ScriptFailure::Command { line, message, .. } = &failure else {
                return Err(TestCaseError::fail(format!("unexpected: {failure}")));
            };
            let (_, cmd) = commands.iter().find(|(l, _)| l == line).expect("a command's line");
            prop_assert!(message.starts_with(cmd.word()), "line {line} `{cmd}`: {message}");
            prop_assert!(message.len() > cmd.word().len() + 2, "line {line}: {message}");
            prop_assert!(failure.to_string().starts_with(&format!("{name}:{line}: ")), "{failure}");
        }
    }
}
