//! Saves survive crashes: `lpt run` on a script that saves three files over and over
//! (saves of one to three tasks, before and after learning, with an episode, many in a row) is
//! killed (SIGKILL) at a deterministic schedule of moments spread over the run. After each
//! kill, every save file holds exactly a complete version that script wrote: the last one the
//! run reported, or the one it was writing when killed; each loads; a temporary file a kill
//! left behind never blocks a later save, which removes it. And loading never writes.

use lpt_workbench::{Command, Workbench};
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant, SystemTime};

use crate::common::saves::{SCENARIO_PATH, bench, cmd};

/// Moments at which a run is killed, spread evenly over the duration of a whole run.
const KILL_POINTS: usize = 48;
const NAMES: [&str; 3] = ["a.json", "b.json", "c.json"];

/// A fresh, empty folder for one use.
fn tmpdir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("lpt-crash-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The script, saving into `dir`.
fn script(dir: &Path) -> Vec<String> {
    let save = |i: usize| format!("save {}", dir.join(NAMES[i % NAMES.len()]).display());
    let mut lines: Vec<String> = vec!["collect 1".into(), save(0), save(1), "collect 1".into(), save(0)];
    lines.extend([
        "learn 1".into(),
        save(1),
        save(2),
        "episode T1 8 agem-me".into(),
        "tick 20".into(),
        save(0),
    ]);
    lines.extend(["collect 1".into(), save(1), "learn 1".into(), save(2), save(0)]);
    lines.extend(["learn 1".into(), save(1), "evaluate".into(), save(2), "run".into(), save(0)]);
    // Many saves in a row: most kills from here on land in one.
    lines.extend((0..60).map(save));
    lines
}

/// Every version each file of the script has, in order: the script run in process.
fn versions(dir: &Path) -> BTreeMap<&'static str, Vec<Vec<u8>>> {
    let mut wb = bench();
    let mut out: BTreeMap<&str, Vec<Vec<u8>>> = BTreeMap::new();
    for line in script(dir) {
        wb.execute(cmd(&line)).unwrap_or_else(|e| panic!("{line}: {e}"));
        if let Some(path) = line.strip_prefix("save ") {
            let name = NAMES.iter().find(|n| path.ends_with(*n)).unwrap();
            out.entry(name).or_default().push(std::fs::read(path).unwrap());
        }
    }
    out
}

/// Start `lpt run` on the script in `dir`.
fn spawn(dir: &Path) -> std::process::Child {
    let path = dir.join("script.lpt");
    std::fs::write(&path, script(dir).join("\n") + "\n").unwrap();
    std::process::Command::new(env!("CARGO_BIN_EXE_lpt"))
        .args(["run", "--scenario", SCENARIO_PATH])
        .arg(&path)
        .current_dir(dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

/// How many saves of each file a run's output reports.
fn reported(lines: &[String]) -> BTreeMap<&'static str, usize> {
    let mut n = BTreeMap::new();
    for l in lines.iter().filter_map(|l| l.strip_prefix("saved ")) {
        if let Some(name) = NAMES.iter().find(|name| l.contains(&format!("/{name} ("))) {
            *n.entry(*name).or_insert(0) += 1;
        }
    }
    n
}

/// The temporary files of `name` in `dir`.
fn temps(dir: &Path, name: &str) -> Vec<PathBuf> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            let f = p.file_name().unwrap().to_string_lossy();
            f.starts_with(&format!(".{name}.")) && f.ends_with(".tmp")
        })
        .collect()
}

#[test]
fn killed_saves_leave_complete_files() {
    let reference = versions(&tmpdir("reference"));
    // One whole run, timed; it writes what the run in process wrote.
    let dir = tmpdir("whole");
    let t0 = Instant::now();
    let out = spawn(&dir).wait_with_output().unwrap();
    let whole = t0.elapsed();
    assert!(out.status.success());
    for name in NAMES {
        assert_eq!(&std::fs::read(dir.join(name)).unwrap(), reference[name].last().unwrap(), "{name}");
    }

    let total: usize = reference.values().map(Vec::len).sum();
    let (mut lost, mut mid_write, mut cleaned, mut interrupted) = (0, 0, 0, 0);
    for k in 0..KILL_POINTS {
        let dir = tmpdir(&format!("kill-{k}"));
        let at = whole.mul_f64((k as f64 + 0.5) / KILL_POINTS as f64);
        let mut child = spawn(&dir);
        let stdout = child.stdout.take().unwrap();
        let reader =
            std::thread::spawn(move || BufReader::new(stdout).lines().map_while(Result::ok).collect());
        std::thread::sleep(at);
        let _ = child.kill(); // SIGKILL; the run may have ended already
        child.wait().unwrap();
        let lines: Vec<String> = reader.join().unwrap();
        let done = reported(&lines);
        interrupted += usize::from(done.values().sum::<usize>() < total);
        for name in NAMES {
            let versions = &reference[name];
            let n = done.get(name).copied().unwrap_or(0);
            let path = dir.join(name);
            let ok = match std::fs::read(&path) {
                // The last version reported, or the next one (written, not reported yet).
                Ok(bytes) => {
                    let is = |i: usize| versions.get(i).is_some_and(|v| *v == bytes);
                    (n > 0 && is(n - 1)) || is(n)
                }
                Err(_) => n == 0,
            };
            if !ok {
                lost += 1;
                eprintln!("kill {k} at {at:?}: {name} is not a complete version ({n} saves reported)");
                continue;
            }
            if path.exists() {
                Workbench::load_file(&path).unwrap_or_else(|e| panic!("kill {k}: {e}"));
            }
            // A temporary file left by the kill does not block the next save, which removes it.
            if !temps(&dir, name).is_empty() {
                mid_write += 1;
                let mut wb = if path.exists() { Workbench::load_file(&path).unwrap() } else { bench() };
                wb.execute(Command::Save(path.display().to_string())).unwrap();
                assert!(temps(&dir, name).is_empty(), "kill {k}: {name}'s temporary file is still there");
                Workbench::load_file(&path).unwrap();
                cleaned += 1;
            }
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
    eprintln!(
        "save_crash: a whole run ({total} saves) takes {whole:?}; {KILL_POINTS} kill points, \
         {interrupted} before the run's end, {lost} saves lost, {mid_write} kills left a temporary \
         file ({cleaned} removed by the next save)"
    );
    assert_eq!(lost, 0, "saves lost");
    // The schedule spreads the kills over the run (timing varies with the machine's load).
    assert!(interrupted >= KILL_POINTS / 4, "only {interrupted} kills interrupted the run");
}

/// Names, sizes, modification times and bytes of every file of a folder.
fn listing(dir: &Path) -> BTreeMap<String, (u64, SystemTime, Vec<u8>)> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .map(|p| {
            let m = std::fs::metadata(&p).unwrap();
            let bytes = if m.is_file() { std::fs::read(&p).unwrap() } else { Vec::new() };
            (p.file_name().unwrap().to_string_lossy().into_owned(), (m.len(), m.modified().unwrap(), bytes))
        })
        .collect()
}

#[test]
fn loading_never_writes() {
    let dir = tmpdir("load-only");
    let good = dir.join("good.json");
    let mut wb = bench();
    for line in ["collect 1", "learn 1", "episode T1 8 agem", "tick 3"] {
        wb.execute(cmd(line)).unwrap();
    }
    wb.execute(Command::Save(good.display().to_string())).unwrap();
    let mut bytes = std::fs::read(&good).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    let bad = dir.join("bad.json");
    std::fs::write(&bad, bytes).unwrap();
    // Modification times have a coarse grain on some file systems: let one pass.
    std::thread::sleep(Duration::from_millis(20));
    let before = listing(&dir);
    // In process (the `load` command, accepted and refused) and through `lpt run`.
    for path in [&good, &bad, &good] {
        let r = wb.execute(Command::Load(path.display().to_string()));
        assert_eq!(r.is_ok(), path == &good, "{}", path.display());
    }
    Workbench::load_file(&good).unwrap();
    let script = std::env::temp_dir().join(format!("lpt-crash-{}-load.lpt", std::process::id()));
    std::fs::write(&script, format!("load {}\nassert learned == 1\n", good.display())).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_lpt"))
        .args(["run", "--scenario", SCENARIO_PATH])
        .arg(&script)
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(listing(&dir), before, "a load changed the folder");
    std::fs::remove_file(script).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
}
