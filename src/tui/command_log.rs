//! The commands the TUI gave the workbench, kept as a script that reproduces its state:
//! running [`CommandLog::script`] headless (`lpt run`, or [`lpt_workbench::Script`]) on the
//! same scenario gives the same [`Workbench::snapshot_bytes`].
//!
//! Only accepted commands are kept (a refused one changed nothing). Work that a `stop` cut
//! short is kept as what it did: `collect all` stopped after two runs is `collect 2`, a `run`
//! stopped after 40 control steps is `tick 40`, `learn all` stopped after its current task is
//! `learn K`, a stopped `evaluate` (which changes nothing) is dropped, and so is work stopped
//! before it did anything. A script has no other way to say where work stopped, and these
//! commands reach the same state (collection commits runs in plan order whatever the timing).

use lpt_workbench::{Command, Count, Workbench};

/// The accepted commands, in order (see the module docs).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CommandLog {
    commands: Vec<Command>,
    /// The logged command whose work is running, if any.
    running: Option<Started>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Started {
    /// Its place in `commands`.
    index: usize,
    before: Progress,
    /// A `stop` was accepted while it ran.
    stopped: bool,
}

/// What work has done so far, in the units of the commands that do it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    runs: usize,
    learned: usize,
    steps: usize,
}

impl Progress {
    /// The workbench's counters now.
    pub fn of(wb: &Workbench) -> Progress {
        Progress { runs: wb.runs().len(), learned: wb.learned(), steps: wb.episode_steps() }
    }
}

impl CommandLog {
    /// Record `cmd`, just accepted by `wb`; `before` is [`Progress::of`] the workbench and
    /// `was_busy` whether it was running work, both taken before `cmd` was applied.
    pub fn record(&mut self, cmd: &Command, wb: &Workbench, before: Progress, was_busy: bool) {
        if was_busy && *cmd == Command::Stop {
            if let Some(s) = &mut self.running {
                s.stopped = true;
            }
            self.settle(wb);
            return;
        }
        self.settle(wb);
        if !was_busy && wb.busy() {
            self.running = Some(Started { index: self.commands.len(), before, stopped: false });
        }
        self.commands.push(cmd.clone());
    }

    /// Once the running work is over, replace a stopped command by what it did.
    pub fn settle(&mut self, wb: &Workbench) {
        let Some(s) = self.running else { return };
        if wb.busy() {
            return;
        }
        self.running = None;
        if !s.stopped {
            return;
        }
        let now = Progress::of(wb);
        let done = match self.commands[s.index] {
            Command::Collect(_) => Some(Command::Collect(Count::N(now.runs - s.before.runs))),
            Command::Learn(_) => Some(Command::Learn(Count::N(now.learned - s.before.learned))),
            Command::Tick(_) | Command::Run => Some(Command::Tick(now.steps - s.before.steps)),
            _ => None,
        };
        match done {
            Some(
                c @ (Command::Collect(Count::N(1..)) | Command::Learn(Count::N(1..)) | Command::Tick(1..)),
            ) => {
                self.commands[s.index] = c;
            }
            _ => {
                self.commands.remove(s.index);
            }
        }
    }

    /// The commands so far (the last one's work may still be running).
    pub fn commands(&self) -> &[Command] {
        &self.commands
    }

    /// The commands as script lines.
    pub fn script(&self) -> String {
        self.commands.iter().map(|c| format!("{c}\n")).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use lpt_scenario::Scenario;

    fn apply(log: &mut CommandLog, wb: &mut Workbench, line: &str) {
        let cmd = Command::parse(line).unwrap().unwrap();
        let (before, busy) = (Progress::of(wb), wb.busy());
        wb.apply(cmd.clone()).unwrap();
        log.record(&cmd, wb, before, busy);
    }

    /// Stopped work is logged as what it did, and the log replays to the same state.
    #[test]
    fn stopped_work_is_logged_as_what_it_did() {
        let mut wb = Workbench::from_scenario(Scenario::quick()).unwrap();
        wb.set_parallel_collect(false);
        let mut log = CommandLog::default();
        apply(&mut log, &mut wb, "collect all");
        wb.advance(5000); // a run or two (2500 to 3700 control steps each) and part of the next
        apply(&mut log, &mut wb, "method agem");
        apply(&mut log, &mut wb, "stop");
        assert_eq!(log.commands().len(), 2);
        apply(&mut log, &mut wb, "evaluate");
        wb.advance(10);
        apply(&mut log, &mut wb, "stop");
        apply(&mut log, &mut wb, "episode S1 10 pp");
        apply(&mut log, &mut wb, "run");
        wb.advance(37);
        apply(&mut log, &mut wb, "stop");
        apply(&mut log, &mut wb, "stop");
        let runs = wb.runs().len();
        assert!((1..wb.plan().len()).contains(&runs), "{runs}");
        assert_eq!(
            log.script(),
            format!("collect {runs}\nmethod agem\nepisode S1 10 pp\ntick 37\nstop\n"),
            "the evaluation stopped before its end changed nothing"
        );
        let mut replay = Workbench::from_scenario(Scenario::quick()).unwrap();
        for c in log.commands() {
            replay.execute(c.clone()).unwrap();
        }
        assert_eq!(replay.snapshot_bytes(), wb.snapshot_bytes());
    }
}
