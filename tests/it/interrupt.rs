//! Ctrl-C during `lpt run`: the run ends at the next consistent point, as `stop`
//! would, says where on stderr, exits with 130, and runs nothing after (no later save); a save
//! written before is intact and loads.

use lpt_workbench::Workbench;
use std::io::{BufRead, BufReader, Read};
use std::process::{Command, Stdio};

#[test]
fn ctrl_c_stops_the_collection_after_a_run_and_exits_130() {
    let dir = std::env::temp_dir().join(format!("lpt-interrupt-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let script = dir.join("long.lpt");
    // The paper stream has over 40 runs: collecting it takes far longer than a signal does.
    std::fs::write(&script, "save before\ncollect all\nsave after\n").unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_lpt"))
        .args(["run", "--scenario", "paper"])
        .arg(&script)
        .current_dir(&dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let mut stdout = Vec::new();
    // Wait for the first collected run: the collection is under way.
    for line in lines.by_ref() {
        let line = line.unwrap();
        let collected = line.starts_with("collect run ");
        stdout.push(line);
        if collected {
            break;
        }
    }
    assert!(stdout.iter().any(|l| l.starts_with("collect run 1/")), "{stdout:?}");
    let kill = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(kill.success());
    stdout.extend(lines.map(|l| l.unwrap()));
    let mut stderr = String::new();
    child.stderr.take().unwrap().read_to_string(&mut stderr).unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "stderr: {stderr}\nstdout: {stdout:?}");
    let name = script.display().to_string();
    assert!(stderr.starts_with(&format!("interrupted (Ctrl-C): {name}:2: interrupted: ")), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    // It stopped after a committed run and said so, in the event stream and on stderr.
    let runs = stdout.iter().filter(|l| l.starts_with("collect run ")).count();
    let stopped = format!("stopped collect after {runs} runs");
    assert_eq!(stdout.last(), Some(&stopped), "{stdout:?}");
    assert!(stderr.contains(&format!("`collect all` stopped after {runs} runs")), "{stderr}");
    // The save before is intact; the one after never ran; no temporary file is left.
    let saves: Vec<String> = std::fs::read_dir(dir.join("saves"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(saves, ["before.lptsave"]);
    let before = Workbench::load_file(&dir.join("saves/before.lptsave")).unwrap();
    assert!(before.runs().is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}
