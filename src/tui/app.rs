//! The glue between the workbench and the TUI: it fills a [`ViewModel`] from the workbench
//! every frame and turns keymap [`Action`]s into workbench [`Command`]s. The same commands a
//! headless script would give, so a session by hand and a script reach the same state.

use super::command_log::{CommandLog, Progress};
use super::keymap::Action;
use super::terminal::AppLike;
use super::view_model::{EpisodeStates, Job, MethodSeries, Overlay, Pose, TaskRow, TaskStatus, ViewModel};
use crate::workbench::{Command, Count, RunStatus, Workbench};
use std::time::Duration;

/// Control steps the episode advances per frame while playing (about 3x real time at 30 fps).
pub const PLAY_STEPS_PER_FRAME: usize = 5;
/// Save name used by the Save key, relative to `saves/`.
pub const TUI_SAVE: &str = "tui";

/// The workbench as an interactive application.
pub struct WorkbenchApp {
    pub wb: Workbench,
    pub playing: bool,
    pub message: String,
    /// What the Save key writes ([`TUI_SAVE`] unless [`with_save_name`](Self::with_save_name)).
    save_name: String,
    last_save: String,
    log: CommandLog,
}

impl WorkbenchApp {
    pub fn new(mut wb: Workbench) -> Self {
        wb.set_overlays(true);
        WorkbenchApp {
            wb,
            playing: false,
            message: "press ? for help".into(),
            save_name: TUI_SAVE.into(),
            last_save: TUI_SAVE.into(),
            log: CommandLog::default(),
        }
    }

    /// Save with the Save key to `name` (a save name or path, as `save NAME`), and load from it
    /// with the Load key until another save or load is given.
    pub fn with_save_name(mut self, name: &str) -> Self {
        self.save_name = name.to_string();
        self.last_save = name.to_string();
        self
    }

    /// The commands given to the workbench so far, as a script that reproduces its state
    /// (see [`CommandLog`]); work still running is logged as started.
    pub fn command_log(&mut self) -> &CommandLog {
        self.log.settle(&self.wb);
        &self.log
    }

    /// What to do each frame while playing: tick the episode when idle, stop at its end.
    fn play(&mut self) {
        if self.playing && !self.wb.busy() {
            match self.wb.episode() {
                Some(e) if !e.is_done() => self.apply(Command::Tick(PLAY_STEPS_PER_FRAME)),
                _ => self.playing = false,
            }
        }
    }

    /// One frame's work with a fixed budget instead of a wall-clock one (deterministic: for
    /// tests and replays): what [`AppLike::on_tick`] does, with `advance(units)`.
    pub fn tick_units(&mut self, units: usize) {
        self.play();
        self.wb.advance(units);
        self.log.settle(&self.wb);
    }

    /// The commands an action stands for (none for view actions and Quit). Step and run start
    /// the scenario's evaluation episode first when there is none.
    pub fn commands_for(&self, action: Action) -> Vec<Command> {
        let start = self.wb.episode().is_none().then(|| self.evaluation_episode());
        match action {
            Action::Step => start.into_iter().chain([Command::Tick(1)]).collect(),
            Action::RunToEnd => start.into_iter().chain([Command::Run]).collect(),
            a => self.command_for(a).into_iter().collect(),
        }
    }

    /// The single command an action stands for, if any.
    fn command_for(&self, action: Action) -> Option<Command> {
        let wb = &self.wb;
        Some(match action {
            Action::NextTask => Command::Collect(Count::N(1)),
            Action::Learn => Command::Learn(Count::N(1)),
            Action::LearnAll => Command::Learn(Count::All),
            Action::Evaluate => Command::Evaluate,
            Action::CycleMethod => {
                let methods = wb.methods();
                let next = (wb.selected_index() + 1) % methods.len().max(1);
                Command::Method(methods[next].name().to_string())
            }
            Action::CycleController => {
                let names = wb.controller_names();
                let i = names.iter().position(|n| n == wb.controller()).unwrap_or(0);
                Command::Controller(names[(i + 1) % names.len()].clone())
            }
            Action::Save => Command::Save(self.save_name.clone()),
            Action::Load => Command::Load(self.last_save.clone()),
            _ => return None,
        })
    }

    /// The scenario's evaluation episode with the selected controller.
    fn evaluation_episode(&self) -> Command {
        let e = &self.wb.scenario().evaluation;
        Command::Episode { section: e.section.clone(), speed: e.speed, controller: None }
    }

    /// Apply a command, reporting the outcome in the status message and keeping it in the
    /// command log when accepted; a save or load also becomes the file the Load key opens.
    pub fn apply(&mut self, cmd: Command) {
        if let Command::Load(name) | Command::Save(name) = &cmd {
            self.last_save = name.clone();
        }
        if matches!(cmd, Command::Learn(_)) && self.wb.tasks().is_empty() {
            self.message = "learn: nothing collected yet: press n to collect a task first".into();
            return;
        }
        let (before, was_busy) = (Progress::of(&self.wb), self.wb.busy());
        self.message = match self.wb.apply(cmd.clone()) {
            Ok(()) => {
                self.log.record(&cmd, &self.wb, before, was_busy);
                format!("{}: ok", cmd.word())
            }
            Err(e) => cmd.error_message(&e),
        };
    }
}

impl AppLike for WorkbenchApp {
    fn view_model(&self) -> ViewModel<'_> {
        let wb = &self.wb;
        let learned = wb.learned();
        let tasks = wb.tasks();
        let runs = wb
            .run_statuses()
            .into_iter()
            .map(|(spec, status)| {
                let label = format!("{}@{} {}", spec.section, spec.speed, spec.profile);
                let mut row = TaskRow::planned(spec.id, label);
                match status {
                    RunStatus::Planned | RunStatus::Collecting => {}
                    RunStatus::Dropped { reason } => row.status = TaskStatus::Dropped(reason),
                    RunStatus::Kept { task, .. } => {
                        row.task = Some(task);
                        row.status = if task < learned { TaskStatus::Learned } else { TaskStatus::Kept };
                        if let Some(t) = tasks.get(task) {
                            row.train = t.train.len();
                            row.test = t.test.len();
                        }
                    }
                }
                row
            })
            .collect();
        let trace = wb.episode_trace();
        let states = wb.episode_states();
        let section_range = wb.episode().map(|e| [e.section().start, e.section().end]);
        ViewModel {
            scenario: wb.scenario().name.clone(),
            method: wb.selected_method().name().to_string(),
            controller: wb.episode_controller().unwrap_or(wb.controller()).to_string(),
            tasks_learned: learned,
            tasks_total: tasks.len(),
            sim_time: wb.sim_time(),
            playing: self.playing,
            job: wb.activity().map(|a| Job {
                progress: (a.total > 0).then(|| a.done as f64 / a.total as f64),
                label: a.label,
            }),
            message: self.message.clone(),
            road: Some(wb.road()),
            section_range,
            trace,
            overlays: wb
                .overlays()
                .iter()
                .map(|o| Overlay { name: &o.controller, trace: o.trace() })
                .collect(),
            vehicle: wb.episode().map(|e| {
                let st = e.state();
                Pose { x: st.x, y: st.y, psi: st.psi, s: trace.last().map_or(0.0, |r| r.s) }
            }),
            preview: None,
            runs,
            methods: wb.results().iter().map(MethodSeries::of_result).collect(),
            memory: wb.memory(),
            memory_diagnostics: wb.memory_diagnostics(),
            episode_states: EpisodeStates {
                coverage: wb.episode_coverage_of(&states).map(|c| c.p95),
                points: states.into_iter().zip(trace).map(|(s, r)| (s, r.delta_cmd)).collect(),
                policy: wb.episode_driven_by_policy(),
                controller: wb.episode_controller().unwrap_or_default().to_string(),
            },
        }
    }

    fn on_action(&mut self, action: Action) -> bool {
        match action {
            Action::Quit => return true,
            Action::PlayPause => {
                self.playing = !self.playing;
                if self.playing && self.wb.episode().is_none_or(|e| e.is_done()) {
                    let cmd = self.evaluation_episode();
                    self.apply(cmd);
                }
            }
            a => {
                for cmd in self.commands_for(a) {
                    // A command that must wait for the previous one's job (tick after episode).
                    if self.wb.busy() && matches!(cmd, Command::Tick(_) | Command::Run) {
                        while !self.wb.advance(1 << 12) {}
                    }
                    self.apply(cmd);
                }
            }
        }
        false
    }

    fn on_command_line(&mut self, line: &str) {
        match Command::parse(line) {
            Ok(Some(cmd)) => self.apply(cmd),
            Ok(None) => {}
            Err(e) => self.message = format!("`{line}`: {e}"),
        }
    }

    fn on_tick(&mut self, budget: Duration) {
        self.play();
        self.wb.advance_for(budget);
        self.log.settle(&self.wb);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;
    use crate::tui::keymap::action_for;
    use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};

    fn fresh() -> Workbench {
        Workbench::from_scenario(Scenario::quick()).unwrap()
    }

    /// Typing keys and running the equivalent script give the same workbench, bit for bit.
    #[test]
    fn key_presses_and_a_script_reach_identical_state() {
        let mut app = WorkbenchApp::new(fresh());
        for key in ['n', 'n', 'l', 'm', 'e', 'c'] {
            let action = action_for(&KeyEvent::new(KeyCode::Char(key), KeyModifiers::NONE))
                .unwrap_or_else(|| panic!("key {key} is bound"));
            assert!(!app.on_action(action));
            assert!(app.message.ends_with(": ok"), "key {key}: {}", app.message);
            app.wb.run_until_idle().unwrap();
        }
        let mut scripted = fresh();
        for line in ["collect 1", "collect 1", "learn 1", "method agem", "evaluate", "controller naive"] {
            scripted.execute(Command::parse(line).unwrap().unwrap()).unwrap();
        }
        assert_eq!(app.wb.snapshot_bytes(), scripted.snapshot_bytes());
        assert_eq!(app.wb.learned(), 1);
        assert_eq!(app.wb.controller(), "naive");
    }

    #[test]
    fn the_view_model_follows_the_workbench() {
        let mut app = WorkbenchApp::new(fresh());
        app.wb.execute(Command::Collect(Count::N(1))).unwrap();
        let vm = app.view_model();
        assert_eq!(vm.scenario, "quick");
        assert_eq!(vm.runs.len(), app.wb.plan().len());
        assert_eq!(vm.tasks_total, 1);
        assert!(vm.road.is_some() && vm.trace.is_empty());
        // Step starts the evaluation episode with the selected controller and ticks it once.
        app.on_action(Action::Step);
        app.wb.run_until_idle().unwrap();
        assert_eq!(app.view_model().trace.len(), 1);
        app.on_action(Action::Step);
        app.wb.run_until_idle().unwrap();
        let vm = app.view_model();
        assert_eq!(vm.trace.len(), 2);
        assert_eq!(vm.section_range, Some([0.0, 320.0]));
        assert!(vm.vehicle.is_some());
    }
}

#[cfg(test)]
mod command_line_tests {
    use super::*;
    use crate::scenario::Scenario;
    use crate::tui::UiState;
    use crate::tui::terminal::{LoopConfig, ScriptedEvents, run_app_with};
    use crossterm::event::KeyCode;
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;

    /// `:` opens the command line; typed script words run as the script command would.
    #[test]
    fn the_command_line_runs_script_commands() {
        let mut app = WorkbenchApp::new(Workbench::from_scenario(Scenario::quick()).unwrap());
        let mut keys = vec![KeyCode::Char(':')];
        keys.extend("collect 1".chars().map(KeyCode::Char));
        keys.push(KeyCode::Enter);
        keys.push(KeyCode::Char(':'));
        keys.extend("bogus".chars().map(KeyCode::Char));
        keys.push(KeyCode::Backspace);
        keys.push(KeyCode::Enter);
        let mut events = ScriptedEvents::keys(keys);
        let mut terminal = Terminal::new(TestBackend::new(100, 30)).unwrap();
        let mut ui = UiState::default();
        run_app_with(&mut terminal, &mut app, &mut ui, &mut events, LoopConfig::default()).unwrap();
        app.wb.run_until_idle().unwrap();
        assert_eq!(app.wb.runs().len(), 1, "collect 1 ran");
        assert!(app.message.contains("`bogu`") && app.message.contains("unknown command"), "{}", app.message);
        assert!(ui.command_line.is_none());
    }
}
