//! The `car` command: the plant changes for the runs not collected yet. The workbench's
//! scenario gains a phase that takes over from the next run ([`PhaseConfig::from_run`]), so the
//! plan, `tasks.json`, saves and the scenario hash say what was driven, and a save reloads to
//! the same plan.

use super::{Event, Result, Workbench, invalid};
use lpt_collect::config::{PhaseConfig, PhaseSchedule};
use lpt_collect::tasks::plan;
use lpt_scenario::world::World;

impl Workbench {
    /// Drive the runs from the next uncollected one on with `car` (a vehicle preset, or
    /// `scenario` for `[vehicle]`) on the road with relative friction `friction` (absent: the
    /// road's own). Refused when every planned run is collected.
    pub(super) fn switch_plant(&mut self, car: &str, friction: Option<f64>) -> Result<()> {
        let next = self.stream.runs.len();
        if next >= self.plan.len() {
            return Err(invalid(format!(
                "car: every planned run is collected ({} of {}): the car would drive nothing",
                next,
                self.plan.len()
            )));
        }
        let vehicle = match car {
            "scenario" => None,
            name => Some(
                lpt_sim::vehicle::presets::preset(name)
                    .ok_or_else(|| invalid(format!("car: unknown preset `{name}`")))?,
            ),
        };
        let mut scenario = self.world.scenario.clone();
        let phases = &scenario.tasks.phases;
        let name = (1..)
            .map(|k| format!("car-{k}"))
            .find(|n| phases.iter().all(|p| p.name != *n))
            .unwrap_or_default();
        scenario.tasks.phases.push(PhaseConfig {
            name: name.clone(),
            vehicle,
            friction,
            section_friction: Default::default(),
            entries: None,
            schedule: PhaseSchedule::After,
            test: None,
            from_run: Some(next),
        });
        scenario.validate().map_err(|(field, message)| invalid(format!("car: {field}: {message}")))?;
        let world = World::new(scenario).map_err(|e| invalid(format!("car: {e}")))?;
        let new_plan = plan(&world);
        // The runs collected stay what they were (the takeover starts after them).
        if new_plan.get(..next) != self.plan.get(..next) {
            return Err(invalid("car: the collected runs would change (not switched)"));
        }
        self.world = world;
        self.plan = new_plan;
        let mu = friction.map_or(String::new(), |f| format!(", road friction {f}"));
        self.events.push(Event::Note {
            message: format!(
                "car: runs {}..{} drive {car}{mu} (phase `{name}`); `collect` drives them, `learn` learns them",
                next + 1,
                self.plan.len()
            ),
        });
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::Workbench;
    use crate::command::Command;
    use lpt_scenario::Scenario;

    fn run(wb: &mut Workbench, line: &str) {
        wb.execute(Command::parse(line).unwrap().unwrap()).unwrap();
    }

    /// After `car`, the next runs drive the preset (their phase says so, the status line names
    /// it), the runs before are untouched, and a save reloads to the same plan and stream.
    #[test]
    fn car_switches_the_runs_not_collected_and_survives_a_save() {
        let mut wb = Workbench::from_scenario(Scenario::quick()).unwrap();
        wb.set_parallel_collect(false);
        run(&mut wb, "collect 2");
        let before = wb.plan.clone();
        run(&mut wb, "car commonroad-bmw-320i 0.8");
        assert_eq!(wb.plan[..2], before[..2]);
        let tag = wb.plan[2].phase.clone().unwrap();
        assert_eq!(
            (tag.name.as_str(), tag.car.as_str(), tag.friction),
            ("car-1", "commonroad-bmw-320i", 0.8)
        );
        assert!(wb.plant_note().unwrap().contains("car commonroad-bmw-320i"), "{:?}", wb.plant_note());
        run(&mut wb, "collect 1");
        let driven = wb.stream.runs[2].spec.phase.clone().unwrap();
        assert_eq!(driven.name, "car-1");
        // The car's world drove it: another car, another run than the scenario's.
        let fresh = {
            let mut w = Workbench::from_scenario(Scenario::quick()).unwrap();
            w.set_parallel_collect(false);
            run(&mut w, "collect 3");
            w.stream
        };
        assert_ne!(
            fresh.runs[2].kept.then(|| &fresh.tasks[2].train),
            wb.stream.runs[2].kept.then(|| &wb.stream.tasks[2].train)
        );
        let again = Workbench::from_snapshot(wb.snapshot()).unwrap();
        assert_eq!((again.plan.clone(), again.stream.clone()), (wb.plan.clone(), wb.stream.clone()));
        // A second switch takes over from the first; back to the scenario's car.
        run(&mut wb, "car scenario");
        assert_eq!(
            wb.plan[3].phase.as_ref().map(|p| (p.name.as_str(), p.car.as_str())),
            Some(("car-2", "[vehicle]"))
        );
        run(&mut wb, "collect all");
        let e = wb.execute(Command::parse("car scenario").unwrap().unwrap()).unwrap_err();
        assert!(e.to_string().contains("every planned run is collected"), "{e}");
    }
}
