//! The glue between the workbench and the TUI: it fills a [`ViewModel`] from the workbench
//! every frame and turns keymap [`Action`]s into workbench [`Command`]s. The same commands a
//! headless script would give, so a session by hand and a script reach the same state.

use super::command_log::{CommandLog, Progress};
use super::keymap::Action;
use super::report::{self, EpisodeLabel, plural};
use super::results::ResultRow;
use super::terminal::AppLike;
use super::view_model::{
    EpisodeStates, FurtherTest, Job, MethodSeries, Overlay, Pose, TaskRow, TaskStatus, ViewModel,
};
use lpt_workbench::{Command, Count, Event, RunStatus, Workbench};
use std::collections::VecDeque;
use std::time::{Duration, Instant};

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
    /// Commands given while a job ran that it would refuse (keys, the `:` line), applied in
    /// order when it ends; `esc` stops the job and drops them. Nothing waits for a job inside
    /// a frame, so the loop always answers.
    queue: VecDeque<Command>,
    /// Tasks learned when the workbench was last saved or loaded (or created).
    saved_learned: usize,
    /// `q` was pressed with unsaved learning: the next `q` (or `y`) quits.
    quit_armed: bool,
    /// `O` was pressed once with unsaved learning: a second `O` loads.
    load_armed: bool,
    /// When the running job started (for its elapsed time and estimate), and the first of
    /// the workbench's events it emitted (for the line that reports it when it ends).
    job_started: Option<Instant>,
    job_events_from: usize,
    /// `evaluate` runs finished (the Results overlay opens on a new one).
    evaluations: usize,
    /// Autopsies finished (the Autopsy report opens when it changes).
    autopsies: usize,
}

impl WorkbenchApp {
    /// A parse error of the command line with what this scenario and the TUI accept: the
    /// scenario's methods and controllers after a method or controller error, its sections
    /// after an episode's, and the TUI's own words after an unknown command.
    fn with_this_scenario(&self, e: &str) -> String {
        let methods: Vec<String> =
            self.wb.controller_names().into_iter().skip(lpt_scenario::world::BASELINES.len()).collect();
        if e.starts_with("method:") {
            format!("{e}; this scenario learns {}", methods.join(", "))
        } else if e.starts_with("controller:") || (e.starts_with("episode:") && e.contains("controller")) {
            format!("{e}; here: {}", self.wb.controller_names().join(", "))
        } else if e.starts_with("unknown command") {
            format!("{e}, or help, q")
        } else {
            e.to_string()
        }
    }

    pub fn new(mut wb: Workbench) -> Self {
        wb.set_overlays(true);
        let saved_learned = wb.learned();
        // Started from a save (`--load`): say what was loaded, and O loads it again.
        let loaded = match wb.events().last() {
            Some(e @ lpt_workbench::event::Event::Loaded { path, .. }) => Some((e.to_string(), path.clone())),
            _ => None,
        };
        let message = match &loaded {
            Some((what, _)) => format!("{what}: l learns on, r drives the selected controller; ? help"),
            None => "start: n collects a task, l learns it, c picks a controller, r drives; ? help".into(),
        };
        let last_save = loaded.map_or_else(|| TUI_SAVE.to_string(), |(_, path)| path);
        WorkbenchApp {
            wb,
            playing: false,
            message,
            save_name: TUI_SAVE.into(),
            last_save,
            log: CommandLog::default(),
            queue: VecDeque::new(),
            saved_learned,
            quit_armed: false,
            load_armed: false,
            job_started: None,
            job_events_from: 0,
            evaluations: 0,
            autopsies: 0,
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
                Some(e) if !e.is_done() => {
                    self.apply(Command::Tick(PLAY_STEPS_PER_FRAME));
                }
                _ => self.playing = false,
            }
        }
    }

    /// One frame's work with a fixed budget instead of a wall-clock one (deterministic: for
    /// tests and replays): what [`AppLike::on_tick`] does, with `advance(units)`.
    pub fn tick_units(&mut self, units: usize) {
        self.play();
        self.wb.advance(units);
        self.after_work();
    }

    /// After a slice of work: settle the command log, then apply the queued commands the
    /// workbench now accepts (up to the first that starts a job).
    fn after_work(&mut self) {
        self.log.settle(&self.wb);
        if !self.wb.busy()
            && let Some(started) = self.job_started.take()
        {
            self.report_since(self.job_events_from, Some(started.elapsed()));
        }
        while !self.wb.busy() {
            let Some(cmd) = self.queue.pop_front() else { break };
            if !self.apply(cmd) && !self.queue.is_empty() {
                let n = self.queue.len();
                self.queue.clear();
                self.message.push_str(&format!(" (dropped {n} queued command{})", plural(n)));
            }
        }
    }

    /// Apply `cmd` now, or queue it behind the running job when the job would refuse it.
    pub fn submit(&mut self, cmd: Command) {
        if self.wb.busy() && !Workbench::accepts_while_busy(&cmd) {
            self.queue.push_back(cmd);
            self.say_queued();
        } else {
            self.apply(cmd);
        }
    }

    /// Set the message to what the events since `from` say (see [`report`]), if anything.
    fn report_since(&mut self, from: usize, elapsed: Option<Duration>) {
        let events = self.wb.events();
        let events = &events[from.min(events.len())..];
        self.evaluations += events.iter().filter(|e| matches!(e, Event::Evaluate { .. })).count();
        self.autopsies += events.iter().filter(|e| matches!(e, Event::Autopsy { .. })).count();
        let episode = self.wb.episode().map(|e| EpisodeLabel {
            controller: self.wb.episode_controller().unwrap_or_default().to_string(),
            section: e.spec.section.clone(),
            speed: e.spec.speed,
        });
        if let Some(line) = report::summarise(events, elapsed, episode.as_ref()) {
            self.message = line;
        }
    }

    /// The message that lists the queue.
    fn say_queued(&mut self) {
        let words: Vec<String> = self.queue.iter().map(Command::to_string).collect();
        self.message = format!("queued after the running job: {} (esc drops)", words.join(", "));
    }

    /// The commands waiting for the running job.
    pub fn queued(&self) -> impl ExactSizeIterator<Item = &Command> {
        self.queue.iter()
    }

    /// `esc`: stop the running job and drop the queue (or say there is nothing to stop).
    fn stop(&mut self) {
        let dropped = std::mem::take(&mut self.queue).len();
        let what = self.wb.activity().map(|a| a.label);
        if let Some(what) = what {
            self.apply(Command::Stop);
            self.message = if self.wb.busy() {
                format!("stopping: {what} (learning ends after the current task)")
            } else {
                format!("stopped: {what}")
            };
        } else {
            self.message = "nothing running to stop".into();
        }
        if dropped > 0 {
            self.message.push_str(&format!("; dropped {dropped} queued command{}", plural(dropped)));
        }
    }

    /// Tasks learned since the last save or load (what quitting would lose), counting a
    /// `learn` still running as unsaved.
    pub fn unsaved_learning(&self) -> bool {
        self.wb.learned() != self.saved_learned || self.wb.is_learning()
    }

    /// The commands an action stands for (none for view actions and Quit). Step and run start
    /// the scenario's evaluation episode (with the selected controller) first when there is
    /// none or the last one has ended.
    pub fn commands_for(&self, action: Action) -> Vec<Command> {
        let start = self.wb.episode().is_none_or(|e| e.is_done()).then(|| self.evaluation_episode());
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
            Action::Autopsy => Command::Autopsy,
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
    /// command log when accepted (returns whether it was). A successful save or load becomes
    /// the file the Load key opens, and what quitting no longer loses.
    pub fn apply(&mut self, cmd: Command) -> bool {
        if matches!(cmd, Command::Learn(_) | Command::Evaluate) && self.wb.tasks().is_empty() {
            self.message = format!("{}: nothing collected yet: press n to collect a task first", cmd.word());
            return false;
        }
        let (before, was_busy) = (Progress::of(&self.wb), self.wb.busy());
        let from = self.wb.events().len();
        match self.wb.apply(cmd.clone()) {
            Ok(()) => {
                self.log.record(&cmd, &self.wb, before, was_busy);
                if let Command::Load(name) | Command::Save(name) = &cmd {
                    self.last_save = name.clone();
                    self.saved_learned = self.wb.learned();
                }
                self.message = match &cmd {
                    Command::Method(m) => {
                        format!(
                            "method {m}: the Memory pane and the curves show it (c chooses what r drives)"
                        )
                    }
                    Command::Controller(c) => format!("controller {c}: the next episode uses it"),
                    _ => format!("{cmd}: ok"),
                };
                if self.wb.busy() && !was_busy {
                    self.job_started = Some(Instant::now());
                    self.job_events_from = from;
                    self.message = format!("{cmd}: running (esc stops)");
                } else {
                    self.report_since(from, None);
                }
                true
            }
            Err(e) => {
                self.message = cmd.error_message(&e);
                false
            }
        }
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
                let label = spec.label();
                let mut row = TaskRow::planned(spec.id, label);
                row.phase = TaskRow::phase_of(spec);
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
            selected_controller: wb.controller().to_string(),
            episode_where: wb.episode().map(|e| format!("{}@{}", e.spec.section, e.spec.speed)),
            plant: wb.plant_note(),
            tasks_learned: learned,
            tasks_total: tasks.len(),
            sim_time: wb.sim_time(),
            playing: self.playing,
            job: wb.activity().map(|a| {
                let progress = (a.total > 0).then(|| a.done as f64 / a.total as f64);
                let elapsed = self.job_started.map(|t| t.elapsed().as_secs_f64());
                // The estimate once there is something to estimate from.
                let remaining = match (progress, elapsed) {
                    (Some(p), Some(e)) if p >= 0.02 && e >= 1.0 => Some((e * (1.0 - p) / p).round() as u64),
                    _ => None,
                };
                Job {
                    elapsed_s: elapsed.map(|e| e as u64),
                    remaining_s: remaining,
                    ..Job::new(a.label, progress)
                }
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
            further_tests: {
                let names: Vec<String> = wb.world().tests.iter().map(|t| t.name.clone()).collect();
                let selected = wb.selected_method();
                wb.results()
                    .iter()
                    .find(|r| r.method == selected)
                    .map_or_else(Vec::new, |r| FurtherTest::last_of(r, &names))
            },
            memory: wb.memory(),
            memory_diagnostics: wb.memory_diagnostics(),
            results: wb
                .results()
                .iter()
                .enumerate()
                .map(|(i, r)| {
                    let k = r.b.len().checked_sub(1);
                    ResultRow {
                        method: r.method.name().to_string(),
                        learned: r.b.len(),
                        b: k.map(|k| r.b.average_mse(k)),
                        bwt: k.and_then(|k| r.b.backward_transfer(k)),
                        forgetting: k.and_then(|k| r.b.forgetting(k)),
                        b_row: r.b.rows().last().cloned().unwrap_or_default(),
                        test: wb
                            .last_test(i)
                            .map(|m| (m.completed, m.failure.clone(), m.max_abs_ey, m.mean_abs_ey)),
                    }
                })
                .collect(),
            episode_states: EpisodeStates {
                coverage: wb.episode_coverage_of(&states).map(|c| c.p95),
                points: states.into_iter().zip(trace).map(|(s, r)| (s, r.delta_cmd)).collect(),
                policy: wb.episode_driven_by_policy(),
                controller: wb.episode_controller().unwrap_or_default().to_string(),
            },
            autopsy: wb.autopsy(),
        }
    }

    fn on_action(&mut self, action: Action) -> bool {
        let armed = std::mem::take(&mut self.quit_armed);
        let load_armed = std::mem::take(&mut self.load_armed);
        let unsaved = || {
            let n = self.wb.learned().abs_diff(self.saved_learned);
            format!(
                "unsaved learning ({n} task{} since the last save{})",
                plural(n),
                if self.wb.is_learning() { ", one running" } else { "" }
            )
        };
        match action {
            Action::Quit if armed || !self.unsaved_learning() => return true,
            Action::Quit => {
                self.quit_armed = true;
                self.message = format!("{}: q or y quits, S saves (and stays)", unsaved());
            }
            Action::Load if !load_armed && self.unsaved_learning() && !self.last_save.is_empty() => {
                self.load_armed = true;
                self.message = format!(
                    "{}: O again loads {} (the learning is lost), S saves first",
                    unsaved(),
                    self.last_save
                );
            }
            Action::Stop => self.stop(),
            Action::PlayPause => {
                self.playing = !self.playing;
                if self.playing && self.wb.episode().is_none_or(|e| e.is_done()) {
                    let cmd = self.evaluation_episode();
                    self.apply(cmd);
                }
            }
            a => {
                // A command that must wait for the previous one's job (a tick after the episode
                // it starts) or for a running job is queued, never waited for here.
                for cmd in self.commands_for(a) {
                    if self.queue.is_empty() {
                        self.submit(cmd);
                    } else {
                        self.queue.push_back(cmd);
                        self.say_queued();
                    }
                }
            }
        }
        false
    }

    fn quit_armed(&self) -> bool {
        self.quit_armed
    }

    fn cancel_quit(&mut self) {
        if std::mem::take(&mut self.quit_armed) {
            self.message = "quit withdrawn: the learning is still unsaved (S saves it)".into();
        }
    }

    fn evaluations(&self) -> usize {
        self.evaluations
    }

    fn autopsies(&self) -> usize {
        self.autopsies
    }

    fn completion_words(&self) -> Vec<String> {
        let mut words: Vec<String> =
            Command::WORDS.iter().filter(|w| **w != "#").map(|w| w.to_string()).collect();
        words.extend(["all", "help", "quit"].map(String::from));
        words.extend(self.wb.controller_names());
        words.extend(self.wb.road().sections().iter().map(|s| s.name.clone()));
        words
    }

    fn on_command_line(&mut self, line: &str) {
        self.quit_armed = false;
        match Command::parse(line) {
            Ok(Some(cmd)) => self.submit(cmd),
            Ok(None) => {}
            Err(e) => self.message = format!("`{line}`: {}", self.with_this_scenario(&e)),
        }
    }

    fn on_tick(&mut self, budget: Duration) {
        self.play();
        self.wb.advance_for(budget);
        self.after_work();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tui::keymap::action_for;
    use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
    use lpt_scenario::Scenario;

    fn fresh() -> Workbench {
        Workbench::from_scenario(Scenario::quick()).unwrap()
    }

    /// A refused command line names what this scenario accepts: its methods, its controllers,
    /// its sections, and the TUI's own words.
    #[test]
    fn command_line_errors_name_what_this_scenario_accepts() {
        let mut app = WorkbenchApp::new(fresh());
        for (line, want) in [
            ("method foo", "this scenario learns naive, agem, agem-me"),
            ("controller xyz", "here: pp, mpc, naive, agem, agem-me"),
            ("fly", "or help, q"),
        ] {
            app.on_command_line(line);
            assert!(app.message.contains(want), "{line}: {}", app.message);
        }
        app.on_command_line("episode S9 10");
        app.wb.run_until_idle().unwrap();
        assert!(app.message.contains("(known: S1, S2, S3)"), "{}", app.message);
    }

    /// Typing keys and running the equivalent script give the same workbench, bit for bit.
    #[test]
    fn key_presses_and_a_script_reach_identical_state() {
        let mut app = WorkbenchApp::new(fresh());
        let said = [
            "collect 1: running",
            "collect 1: running",
            "learn 1: running",
            "method agem:",
            "evaluate: running",
            "controller naive:",
        ];
        for (key, said) in ['n', 'n', 'l', 'm', 'e', 'c'].into_iter().zip(said) {
            let action = action_for(&KeyEvent::new(KeyCode::Char(key), KeyModifiers::NONE))
                .unwrap_or_else(|| panic!("key {key} is bound"));
            assert!(!app.on_action(action));
            assert!(app.message.starts_with(said), "key {key}: {}", app.message);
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
        // Step starts the evaluation episode with the selected controller and ticks it once
        // (the tick queued behind the episode's start).
        let settle = |app: &mut WorkbenchApp| {
            while app.wb.busy() || app.queued().len() > 0 {
                app.tick_units(1 << 14);
            }
        };
        app.on_action(Action::Step);
        settle(&mut app);
        assert_eq!(app.view_model().trace.len(), 1);
        app.on_action(Action::Step);
        settle(&mut app);
        let vm = app.view_model();
        assert_eq!(vm.trace.len(), 2);
        assert_eq!(vm.section_range, Some([0.0, 320.0]));
        assert!(vm.vehicle.is_some());
    }
}

#[cfg(test)]
mod command_line_tests {
    use super::*;
    use crate::tui::UiState;
    use crate::tui::terminal::{LoopConfig, ScriptedEvents, run_app_with};
    use crossterm::event::KeyCode;
    use lpt_scenario::Scenario;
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

#[cfg(test)]
mod autopsy_tests {
    use super::*;
    use crate::tui::UiState;
    use crate::tui::render::{buffer_text, render};
    use crate::tui::terminal::{LoopConfig, ScriptedEvents, dispatch, run_app_with};
    use crossterm::event::{Event, KeyCode, KeyEvent, KeyModifiers};
    use lpt_scenario::Scenario;
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;

    fn screen(w: u16, h: u16, app: &WorkbenchApp, ui: &UiState) -> String {
        let mut t = Terminal::new(TestBackend::new(w, h)).unwrap();
        t.draw(|f| {
            render(f, f.area(), &app.view_model(), ui);
        })
        .unwrap();
        buffer_text(t.backend().buffer())
    }

    /// After a policy's failed drive `a` runs its autopsy in the background; the report opens
    /// by itself when it is done (at every size), the Memory pane marks the entries nearest the
    /// window, `a` closes and reopens the report, esc closes it, and a new episode drops it.
    #[test]
    fn a_opens_the_autopsy_of_a_failed_drive() {
        let mut wb = Workbench::from_scenario(Scenario::quick()).unwrap();
        for line in ["collect all", "learn all", "method agem-me", "episode S1 14 agem-me", "run"] {
            wb.execute(Command::parse(line).unwrap().unwrap()).unwrap();
        }
        let mut app = WorkbenchApp::new(wb);
        let mut ui = UiState::default();
        let a = Some(Event::Key(KeyEvent::new(KeyCode::Char('a'), KeyModifiers::NONE)));
        let mut events = ScriptedEvents::new(std::iter::once(a).chain(std::iter::repeat_n(None, 400)));
        let mut terminal = Terminal::new(TestBackend::new(120, 36)).unwrap();
        run_app_with(&mut terminal, &mut app, &mut ui, &mut events, LoopConfig::default()).unwrap();
        assert!(!app.wb.busy(), "the autopsy finished within the frames");
        assert!(ui.show_autopsy, "the report opened by itself: {}", app.message);
        assert!(
            app.message.starts_with("autopsy of agem-me after task 4: beyond the tyres"),
            "{}",
            app.message
        );
        for (w, h) in [(200, 50), (120, 36), (80, 24)] {
            let t = screen(w, h, &app, &ui);
            assert!(t.contains("Autopsy of the last drive"), "{w}x{h}:\n{t}");
            assert!(t.contains("agem-me after task 4: beyond the tyres"), "{w}x{h}:\n{t}");
        }
        assert!(!dispatch(Action::Autopsy, &mut app, &mut ui) && !ui.show_autopsy, "a closes it");
        let t = screen(200, 50, &app, &ui);
        assert!(t.contains("nearest the autopsy window"), "the Memory pane marks the entries:\n{t}");
        // A row (right after the pane's border), not the title, starts with the mark.
        assert!(t.lines().any(|l| l.contains("│»")), "the memory table scrolled to a marked entry:\n{t}");
        assert!(t.contains("autopsy"), "the Trace pane's legend names the window:\n{t}");
        assert!(!dispatch(Action::Autopsy, &mut app, &mut ui) && ui.show_autopsy, "a opens it again");
        assert!(!app.wb.busy(), "without running it again");
        assert!(!dispatch(Action::Stop, &mut app, &mut ui) && !ui.show_autopsy, "esc closes it");
        app.wb.execute(Command::parse("episode S1 10 mpc").unwrap().unwrap()).unwrap();
        assert!(app.view_model().autopsy.is_none(), "a new episode has none");
        app.on_action(Action::Autopsy);
        app.wb.run_until_idle().unwrap();
        assert!(app.message.contains("still running"), "{}", app.message);
    }
}

#[cfg(test)]
mod queue_tests {
    use super::*;
    use crate::tui::UiState;
    use crate::tui::terminal::{LoopConfig, ScriptedEvents, run_app_with};
    use crossterm::event::{Event, KeyCode, KeyEvent, KeyModifiers};
    use lpt_scenario::Scenario;
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;

    fn key(c: char) -> Option<Event> {
        Some(Event::Key(KeyEvent::new(KeyCode::Char(c), KeyModifiers::NONE)))
    }

    /// A workbench with two tasks collected, learning them with a budget of 1 ms per frame
    /// (the job outlives the test's frames).
    fn learning_app() -> WorkbenchApp {
        let mut wb = Workbench::from_scenario(Scenario::quick()).unwrap();
        wb.execute(Command::Collect(Count::N(2))).unwrap();
        let mut app = WorkbenchApp::new(wb);
        app.on_action(Action::LearnAll);
        assert!(app.wb.is_learning());
        app
    }

    /// While `learn` runs, `r` and `s` are queued (not waited for), `q` is answered in the next
    /// frame (it asks, as learning is unsaved), and `y` quits: the job is still running.
    #[test]
    fn keys_during_a_long_job_never_wait_for_it() {
        let mut app = learning_app();
        let cfg = LoopConfig { frame: Duration::ZERO, tick_budget: Duration::from_millis(1) };
        let mut events = ScriptedEvents::new([key('r'), key('s'), None, key('q'), key('y'), key('n')]);
        let mut terminal = Terminal::new(TestBackend::new(100, 30)).unwrap();
        run_app_with(&mut terminal, &mut app, &mut UiState::default(), &mut events, cfg).unwrap();
        assert_eq!(events.polls, 5, "the loop ended on `y`, right after `q`");
        assert!(app.wb.is_learning(), "no key waited for the job");
        // `r` and `s` each start the evaluation episode first (there is none yet).
        let queued: Vec<String> = app.queued().map(Command::to_string).collect();
        assert_eq!(queued, ["episode S1 10", "run", "episode S1 10", "tick 1"]);
        assert!(app.message.starts_with("unsaved learning"), "{}", app.message);
    }

    /// The queue runs in order once the job ends; `esc` stops the job and drops it.
    #[test]
    fn the_queue_runs_after_the_job_and_esc_drops_it() {
        let mut app = learning_app();
        app.on_action(Action::RunToEnd);
        assert_eq!(app.queued().len(), 2);
        assert!(app.message.contains("queued after the running job: episode S1 10, run"), "{}", app.message);
        while app.wb.busy() || app.queued().len() > 0 {
            app.tick_units(1 << 14);
        }
        assert_eq!(app.wb.learned(), 2);
        assert!(app.wb.episode().is_some_and(|e| e.is_done()), "the queued run drove the episode");
        let mut app = learning_app();
        app.on_action(Action::Step);
        app.on_action(Action::Stop);
        assert_eq!(app.queued().len(), 0);
        assert!(
            app.message.contains("stopping: learning") && app.message.contains("dropped 2"),
            "{}",
            app.message
        );
        while app.wb.busy() {
            app.tick_units(1 << 14);
        }
        assert_eq!(app.wb.learned(), 1, "the task being learned was finished, the next not begun");
        assert!(app.wb.episode().is_none(), "the dropped commands did not run");
        app.on_action(Action::Stop);
        assert_eq!(app.message, "nothing running to stop");
    }

    /// `q` quits at once when nothing is unsaved; after learning it asks once, and any other
    /// action in between cancels the question; a save makes it quit at once again.
    #[test]
    fn quitting_with_unsaved_learning_asks_once() {
        let mut app = WorkbenchApp::new(Workbench::from_scenario(Scenario::quick()).unwrap());
        assert!(app.on_action(Action::Quit));
        let mut app = learning_app();
        while app.wb.busy() {
            app.tick_units(1 << 14);
        }
        assert!(!app.on_action(Action::Quit) && app.quit_armed());
        assert!(!app.on_action(Action::CycleMethod) && !app.quit_armed());
        assert!(!app.on_action(Action::Quit));
        assert!(app.on_action(Action::Quit));
        // A view key or a key bound to nothing withdraws the question, and the message says so.
        let mut ui = UiState::default();
        assert!(!app.on_action(Action::Quit) && app.quit_armed());
        assert!(!crate::tui::terminal::dispatch(Action::CycleScatterX, &mut app, &mut ui));
        assert!(!app.quit_armed() && app.message.starts_with("quit withdrawn"), "{}", app.message);
        // Through the loop: q, F5 (unbound), y. Had F5 left the question standing, y would quit;
        // withdrawn, y is the scatter's y-axis key. (The source then answers Ctrl-C: asks, quits.)
        let mut terminal = Terminal::new(TestBackend::new(80, 24)).unwrap();
        let mut events = ScriptedEvents::keys([KeyCode::Char('q'), KeyCode::F(5), KeyCode::Char('y')]);
        run_app_with(&mut terminal, &mut app, &mut ui, &mut events, LoopConfig::default()).unwrap();
        assert_eq!(ui.scatter_y, UiState::default().scatter_y + 1, "y reached the scatter");
        assert!(events.polls >= 5, "Ctrl-C asked once before it quit: {} polls", events.polls);
        let dir = std::env::temp_dir().join(format!("lpt-quit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        app.apply(Command::Save(dir.join("q.lptsave").display().to_string()));
        assert!(app.on_action(Action::Quit), "{}", app.message);
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// Started from a save, the first message says what was loaded and `O` loads it again.
    #[test]
    fn starting_from_a_save_says_what_was_loaded() {
        let dir = std::env::temp_dir().join(format!("lpt-start-load-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let save = dir.join("s.lptsave").display().to_string();
        let mut wb = Workbench::from_scenario(Scenario::quick()).unwrap();
        wb.execute(Command::Save(save.clone())).unwrap();
        let mut wb = Workbench::from_scenario(Scenario::quick()).unwrap();
        wb.execute(Command::Load(save.clone())).unwrap();
        let app = WorkbenchApp::new(wb);
        assert!(app.message.starts_with(&format!("loaded {save} (0 tasks, 0 learned)")), "{}", app.message);
        assert_eq!(app.last_save, save);
        assert!(
            WorkbenchApp::new(Workbench::from_scenario(Scenario::quick()).unwrap())
                .message
                .starts_with("start: ")
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// `O` with unsaved learning asks first (as `q` does): the first press only says what
    /// would be lost, another key withdraws it, a second `O` loads.
    #[test]
    fn loading_over_unsaved_learning_asks_once() {
        let dir = std::env::temp_dir().join(format!("lpt-load-ask-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut app = WorkbenchApp::new(Workbench::from_scenario(Scenario::quick()).unwrap());
        let save = dir.join("o.lptsave").display().to_string();
        app.apply(Command::Save(save.clone()));
        assert_eq!(app.last_save, save);
        for cmd in [
            Command::Collect(lpt_workbench::command::Count::N(1)),
            Command::Learn(lpt_workbench::command::Count::N(1)),
        ] {
            app.apply(cmd);
            while app.wb.busy() {
                app.tick_units(1 << 14);
            }
        }
        assert_eq!(app.wb.learned(), 1, "{}", app.message);
        assert!(!app.on_action(Action::Load));
        assert!(
            app.message.contains("O again loads") && app.message.contains("unsaved learning"),
            "{}",
            app.message
        );
        assert_eq!(app.wb.learned(), 1, "nothing loaded yet");
        app.on_action(Action::CycleMethod);
        app.on_action(Action::Load);
        assert_eq!(app.wb.learned(), 1, "another key withdrew the question");
        app.on_action(Action::Load);
        while app.wb.busy() {
            app.tick_units(1 << 14);
        }
        assert_eq!(app.wb.learned(), 0, "the second O loaded the save: {}", app.message);
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// `e` and `l` with nothing collected say what to do instead of running; a refused `load`
    /// does not become what the Load key opens next.
    #[test]
    fn refusals_say_why_and_keep_the_last_save() {
        let mut app = WorkbenchApp::new(Workbench::from_scenario(Scenario::quick()).unwrap());
        app.on_action(Action::Evaluate);
        assert!(!app.wb.busy());
        assert!(app.message.starts_with("evaluate: nothing collected yet: press n"), "{}", app.message);
        app.on_action(Action::Learn);
        assert!(app.message.starts_with("learn: nothing collected yet"), "{}", app.message);
        app.on_command_line("load /no/such/save.lptsave");
        assert!(app.message.contains("load"), "{}", app.message);
        assert_eq!(app.commands_for(Action::Load), vec![Command::Load(TUI_SAVE.into())]);
    }
}
