//! `lpt autopsy`: why a closed-loop test of a results folder went as it did. The seed's method
//! is re-learned (deterministic), the test re-driven and checked against `results.json`, and
//! examined ([`lpt_study::autopsy`]): a text report on stdout, and per test a JSON and an SVG
//! of the window in `--out`.

use anyhow::{Context, bail};
use lpt_base::files::write_atomic;
use lpt_learn::strategy::Method;
use lpt_scenario::Scenario;
use lpt_scenario::world::World;
use lpt_study::autopsy::{AutopsySettings, Examined, examine_run, to_text};
use lpt_study::summary::{ClosedLoopEntry, SeedResults};
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
#[command(group(clap::ArgGroup::new("which").required(true).args(["task", "failed"])))]
pub struct AutopsyArgs {
    /// A seed folder (with results.json) or a folder of seed_* folders (then --seed).
    pub dir: PathBuf,
    /// The seed, when DIR holds several.
    #[arg(long)]
    pub seed: Option<u64>,
    /// The method whose test to examine.
    #[arg(long)]
    pub method: String,
    /// The test after this 1-based task.
    #[arg(long, value_name = "K")]
    pub task: Option<usize>,
    /// Every failed test of the method on this seed.
    #[arg(long)]
    pub failed: bool,
    /// A further test (`[[evaluation.tests]]`) by name instead of the evaluation test.
    #[arg(long, value_name = "NAME")]
    pub test: Option<String>,
    /// The scenario (file or built-in name); default: `scenario.toml` in the folder or its
    /// parent, else the built-in scenario whose hash matches results.json.
    #[arg(long)]
    pub scenario: Option<String>,
    /// Where the JSON and SVG go (default: DIR's seed folder, `autopsy/`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Seconds before the critical step shown.
    #[arg(long, default_value_t = AutopsySettings::default().window)]
    pub window: f64,
    /// Training samples in the onset's neighbourhood.
    #[arg(long, default_value_t = AutopsySettings::default().neighbours)]
    pub neighbours: usize,
    /// A policy knew the neighbourhood at MSE <= this times the learner's fresh fit.
    #[arg(long, default_value_t = AutopsySettings::default().known_factor)]
    pub known_factor: f64,
    /// A state is outside experience beyond this times the held-out spacing.
    #[arg(long, default_value_t = AutopsySettings::default().outside_factor)]
    pub outside_factor: f64,
    /// Seconds inside experience that make a settled stretch (the excursion starts after the last).
    #[arg(long, default_value_t = AutopsySettings::default().settle)]
    pub settle: f64,
    /// Beyond the tyres at this share of the grip limit.
    #[arg(long, default_value_t = AutopsySettings::default().tyre_share)]
    pub tyre_share: f64,
}

pub fn run(a: AutopsyArgs) -> anyhow::Result<()> {
    let settings = AutopsySettings {
        window: a.window,
        neighbours: a.neighbours,
        known_factor: a.known_factor,
        outside_factor: a.outside_factor,
        tyre_share: a.tyre_share,
        settle: a.settle,
    };
    anyhow::ensure!(settings.window.is_finite() && settings.window >= 0.0, "--window: must be >= 0 s");
    anyhow::ensure!(settings.settle.is_finite() && settings.settle >= 0.0, "--settle: must be >= 0 s");
    anyhow::ensure!(settings.neighbours >= 1, "--neighbours: must be at least 1");
    for (v, flag) in [
        (settings.known_factor, "--known-factor"),
        (settings.outside_factor, "--outside-factor"),
        (settings.tyre_share, "--tyre-share"),
    ] {
        anyhow::ensure!(v.is_finite() && v > 0.0, "{flag}: must be > 0");
    }
    let folder = seed_folder(&a.dir, a.seed)?;
    let path = folder.join("results.json");
    let text = std::fs::read_to_string(&path).with_context(|| format!("{}: cannot read", path.display()))?;
    let results = SeedResults::parse(&text)
        .map_err(|e| anyhow::anyhow!("{}: not a valid results.json: {e}", path.display()))?;
    let method = Method::parse(&a.method).map_err(anyhow::Error::msg)?;
    let record = results.methods.get(method.name()).ok_or_else(|| {
        anyhow::anyhow!(
            "{}: no method `{}` (it has {})",
            path.display(),
            method.name(),
            results.methods_list.join(", ")
        )
    })?;
    let tests: &[ClosedLoopEntry] = match &a.test {
        None => &record.closed_loop,
        Some(name) => record.tests.get(name).map(Vec::as_slice).ok_or_else(|| {
            anyhow::anyhow!(
                "{}: no further test `{name}` (it has {})",
                path.display(),
                results.tests_list.join(", ")
            )
        })?,
    };
    let after: Vec<usize> = match a.task {
        Some(k) => {
            anyhow::ensure!(
                (1..=tests.len()).contains(&k),
                "--task {k}: the folder has tests after tasks 1..={}",
                tests.len()
            );
            vec![k]
        }
        None => tests.iter().enumerate().filter(|(_, t)| !t.completed).map(|(i, _)| i + 1).collect(),
    };
    if after.is_empty() {
        outln!("{} seed {}: every test completed, nothing failed to examine", method.name(), results.seed)?;
        return Ok(());
    }
    let base = scenario_of(&folder, a.scenario.as_deref(), &results.scenario_hash)?;
    let world = World::new(Scenario { seed: results.seed, ..base }).map_err(anyhow::Error::msg)?;
    let stream = lpt_collect::tasks::collect(&world, true);
    anyhow::ensure!(
        stream.tasks.len() == results.tasks,
        "the scenario collects {} tasks where results.json has {}: not the run that made this folder",
        stream.tasks.len(),
        results.tasks
    );
    let examined = examine_run(&world, &stream.tasks, method, a.test.as_deref(), &after, &settings)
        .map_err(anyhow::Error::msg)?;
    let out = a.out.clone().unwrap_or_else(|| folder.join("autopsy"));
    std::fs::create_dir_all(&out).with_context(|| format!("{}: cannot create", out.display()))?;
    for e in &examined {
        let k = e.autopsy.task;
        check_against(e, tests.get(k - 1))?;
        let test = a.test.as_deref().unwrap_or("evaluation");
        let title = format!("{} seed {} after task {k} on {test}", e.method, e.seed);
        outln!("{}", to_text(&e.autopsy, &title))?;
        let stem = format!("autopsy_{}_{}_task_{k}", e.method, a.test.as_deref().unwrap_or("test"));
        let json = serde_json::to_string_pretty(e)? + "\n";
        write_atomic(&out.join(format!("{stem}.json")), json.as_bytes()).map_err(anyhow::Error::msg)?;
        lpt_study::report::autopsy::figure(&e.autopsy, &title, &out.join(format!("{stem}.svg")))?;
    }
    let verdicts: Vec<String> =
        examined.iter().map(|e| format!("task {}: {}", e.autopsy.task, e.autopsy.verdict)).collect();
    outln!("autopsy {} seed {}: {} -> {}", method.name(), results.seed, verdicts.join("; "), out.display())?;
    Ok(())
}

/// The re-driven test must be the one results.json recorded.
fn check_against(e: &Examined, recorded: Option<&ClosedLoopEntry>) -> anyhow::Result<()> {
    let k = e.autopsy.task;
    let Some(r) = recorded else { bail!("results.json has no test after task {k}") };
    let same_ey = r.max_abs_ey.is_none_or(|m| m == e.metrics.max_abs_ey || !m.is_finite());
    if r.completed != e.metrics.completed || !same_ey {
        bail!(
            "the test after task {k} re-drives differently (completed {} max|e_y| {:.6} against results.json's {} {:?}): the folder was made by another build or scenario",
            e.metrics.completed,
            e.metrics.max_abs_ey,
            r.completed,
            r.max_abs_ey
        );
    }
    Ok(())
}

/// The seed folder: DIR itself, or its `seed_S` (the only one when --seed is not given).
fn seed_folder(dir: &Path, seed: Option<u64>) -> anyhow::Result<PathBuf> {
    if dir.join("results.json").exists() {
        return Ok(dir.to_path_buf());
    }
    if let Some(s) = seed {
        let f = dir.join(format!("seed_{s}"));
        anyhow::ensure!(f.join("results.json").exists(), "{}: no results.json", f.display());
        return Ok(f);
    }
    let entries =
        std::fs::read_dir(dir).with_context(|| format!("{}: cannot read the folder", dir.display()))?;
    let mut seeds: Vec<PathBuf> = entries
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.join("results.json").exists())
        .collect();
    seeds.sort();
    match seeds.as_slice() {
        [one] => Ok(one.clone()),
        [] => bail!("{}: no results.json here or in a seed folder", dir.display()),
        _ => bail!("{}: {} seed folders, name one with --seed", dir.display(), seeds.len()),
    }
}

/// The scenario that made the folder: `--scenario`, else `scenario.toml` beside it or in its
/// parent, else the built-in scenario with its hash; it must have `hash`.
fn scenario_of(folder: &Path, given: Option<&str>, hash: &str) -> anyhow::Result<Scenario> {
    let mut tried = Vec::new();
    let candidates: Vec<String> = match given {
        Some(g) => vec![g.to_string()],
        None => {
            let beside = [folder.join("scenario.toml"), folder.join("../scenario.toml")];
            let files = beside.into_iter().filter(|p| p.is_file()).map(|p| p.display().to_string());
            files.chain(lpt_scenario::BUILT_IN_NAMES.iter().map(|n| n.to_string())).collect()
        }
    };
    for c in &candidates {
        match super::load_scenario(Some(c)) {
            Ok(s) if s.seedless_hash() == hash => return Ok(s),
            Ok(_) => tried.push(format!("{c} (another hash)")),
            Err(e) if given.is_some() => return Err(e),
            Err(_) => tried.push(format!("{c} (unreadable)")),
        }
    }
    bail!(
        "no scenario with results.json's hash {hash} (tried {}); pass the one that made it with --scenario",
        tried.join(", ")
    )
}
