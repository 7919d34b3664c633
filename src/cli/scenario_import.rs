//! `lpt scenario import FILE --out scenario.toml`: a complete scenario from a road file (the
//! paper's settings with this road), its sections proposed from curvature
//! ([`lpt_sim::road::propose`]), checked before it is written.

use anyhow::Context;
use lpt_scenario::{PAPER_TOML, Scenario};
use lpt_sim::road::Road;
use lpt_sim::road::{LaneSpec, RoadSource};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct ImportArgs {
    /// Road file: OpenDRIVE (`.xodr`) or a centre-line CSV (anything else).
    pub file: PathBuf,
    /// The scenario file to write (refused when it exists).
    #[arg(long)]
    pub out: PathBuf,
    /// CSV: the points are a closed lap.
    #[arg(long)]
    pub closed: bool,
    /// OpenDRIVE: the road id (default: the file's first road).
    #[arg(long)]
    pub road: Option<String>,
    /// OpenDRIVE: the lane, an id relative to the driving direction, `right` (default) or
    /// `reference`.
    #[arg(long, allow_hyphen_values = true)]
    pub lane: Option<String>,
}

pub fn run(a: ImportArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        !a.out.exists(),
        "{}: exists; choose another --out (nothing was written)",
        a.out.display()
    );
    let out_dir = match a.out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let relative = relative_path(&out_dir, &a.file)?;
    let xodr = a.file.extension().is_some_and(|e| e.eq_ignore_ascii_case("xodr"));
    let lane =
        a.lane.as_deref().map(|l| l.parse::<i32>().map_or(LaneSpec::Name(l.to_string()), LaneSpec::Id));
    let name = relative.display().to_string();
    let source = if xodr {
        RoadSource { xodr: Some(name), road: a.road.clone(), lane, ..Default::default() }
    } else {
        anyhow::ensure!(a.road.is_none() && lane.is_none(), "--road and --lane apply to OpenDRIVE files");
        RoadSource { csv: Some(name), closed: a.closed, ..Default::default() }
    };
    let read = lpt_sim::road::source::read(&source, &out_dir).map_err(anyhow::Error::msg)?;
    let road = Road::from_waypoints(&read.points, 0.1).map_err(anyhow::Error::msg)?;
    // A closed track's first lap ends where its first point comes round again.
    let lap = match (read.lap_end, read.points.first()) {
        (Some(_), Some(p)) => road.project(p[0], p[1], Some(road.length())).s,
        _ => road.length(),
    };
    let lap = if lap > 1.0 { lap } else { road.length() };
    let sections = lpt_sim::road::propose::propose(&road, lap);
    let stem = a.file.file_stem().map_or("imported".into(), |s| s.to_string_lossy().to_string());
    let text = scenario_text(&stem, &a.file, &source, &sections, &road)?;
    let out_name = a.out.display().to_string();
    let scenario = Scenario::from_toml_str(&text, &out_name)
        .with_context(|| "the imported scenario does not validate (nothing was written)")?;
    lpt_base::files::write_atomic(&a.out, text.as_bytes()).map_err(anyhow::Error::msg)?;
    outln!("wrote {out_name}: scenario `{}` on {}", scenario.name, read.account)?;
    for s in &sections {
        outln!(
            "  {} {:.0} .. {:.0} m, min radius {:.1} m{}",
            s.name,
            s.start,
            s.end,
            road.min_radius(s.start, s.end),
            if s.name == "S1" { " (test)" } else { " (training)" }
        )?;
    }
    outln!("check it with `lpt scenario check {out_name}`; edit the sections and settings as you need")?;
    Ok(())
}

/// The paper's scenario text with `[road]` (up to `[vehicle]`) replaced by this road.
fn scenario_text(
    name: &str,
    file: &Path,
    source: &RoadSource,
    sections: &[lpt_sim::road::SectionConfig],
    road: &Road,
) -> anyhow::Result<String> {
    let (Some(start), Some(end)) = (PAPER_TOML.find("[road]"), PAPER_TOML.find("[vehicle]")) else {
        anyhow::bail!("the embedded paper scenario has no [road] or [vehicle] table");
    };
    let mut t = format!(
        "# Imported by `lpt scenario import` from {}: the paper's settings (scenarios/paper.toml) with\n\
         # this road. The sections are proposed from curvature (README, \"Road files\"): edit them.\n",
        file.display()
    );
    let head = PAPER_TOML.get(..start).unwrap_or("");
    let head: String = head.lines().filter(|l| !l.starts_with('#')).map(|l| format!("{l}\n")).collect();
    t.push_str(&head.replacen("name = \"paper\"", &format!("name = {}", toml_string(name)), 1));
    let src = toml::Value::try_from(source)?;
    writeln!(t, "[road]\nsample_step = 0.1\nsource = {src}\n")?;
    writeln!(
        t,
        "# Road length {:.1} m, min radius {:.1} m.",
        road.length(),
        road.min_radius(0.0, road.length())
    )?;
    for s in sections {
        let role = if s.name == "S1" { "test section (tightest turn)" } else { "training section" };
        writeln!(
            t,
            "[[road.sections]]  # {role}\nname = \"{}\"\nstart = {:.1}\nend = {:.1}\n",
            s.name, s.start, s.end
        )?;
    }
    t.push_str(PAPER_TOML.get(end..).unwrap_or(""));
    Ok(t)
}

/// A TOML basic string.
fn toml_string(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

/// `file` relative to the folder `dir` (both must exist), with `..` where they part (a plain
/// `../roads/x.csv`, never `./`); the absolute path when they share no folder but the root (a
/// climb to `/` and down again says nothing the absolute path does not).
fn relative_path(dir: &Path, file: &Path) -> anyhow::Result<PathBuf> {
    let d = dir.canonicalize().with_context(|| format!("{}: no such folder", dir.display()))?;
    let f = file.canonicalize().with_context(|| format!("{}: cannot read", file.display()))?;
    let common = d.components().zip(f.components()).take_while(|(a, b)| a == b).count();
    let roots = f
        .components()
        .take_while(|c| matches!(c, std::path::Component::RootDir | std::path::Component::Prefix(_)))
        .count();
    if common <= roots && roots > 0 {
        return Ok(f);
    }
    let mut r = PathBuf::new();
    for _ in d.components().skip(common) {
        r.push("..");
    }
    for c in f.components().skip(common) {
        r.push(c);
    }
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::relative_path;
    use std::path::PathBuf;

    /// A sibling folder's file is `../roads/x.csv`; one that shares only the root is absolute.
    #[test]
    fn road_paths_are_plain() {
        let base = std::env::temp_dir().join(format!("lpt-relpath-{}", std::process::id()));
        std::fs::create_dir_all(base.join("scenarios")).unwrap();
        std::fs::create_dir_all(base.join("roads")).unwrap();
        let road = base.join("roads/x.csv");
        std::fs::write(&road, "0,0\n").unwrap();
        assert_eq!(relative_path(&base.join("scenarios"), &road).unwrap(), PathBuf::from("../roads/x.csv"));
        assert_eq!(relative_path(&base.join("roads"), &road).unwrap(), PathBuf::from("x.csv"));
        // A folder that shares only the root with the road (the root itself): the absolute path.
        let abs = road.canonicalize().unwrap();
        assert_eq!(relative_path(std::path::Path::new("/"), &road).unwrap(), abs);
        std::fs::remove_dir_all(&base).unwrap();
    }
}
