//! The sink contract: `begin` once, every step in order, `finish` once with how the run ended;
//! a sink stops a run by returning `ControlFlow::Break`, and the run ends after that step.

use grainflow_sim::{ControlFlow, RunEnd, Scene, StepSink, StepView, StopWhen, World, run_scene};

const SCENE: &str = "seed = 3\n[grains]\ncount = 40\n[flow]\npacking_fraction = 0.5\n\
                     restitution = 0.5\n[time]\ndt = 1e-3\nstrain = 0.05\n";

/// Records the calls it receives; stops after step `stop_after` if given.
#[derive(Default)]
struct Calls {
    log: Vec<String>,
    stop_after: Option<u64>,
}

impl StepSink for Calls {
    type Error = std::convert::Infallible;
    fn begin(&mut self) -> Result<(), Self::Error> {
        self.log.push("begin".into());
        Ok(())
    }
    fn step(&mut self, s: &StepView<'_>) -> Result<ControlFlow<()>, Self::Error> {
        self.log.push(format!("step {}", s.step));
        Ok(if Some(s.step) == self.stop_after {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        })
    }
    fn finish(&mut self, end: RunEnd) -> Result<(), Self::Error> {
        self.log.push(format!("finish {end:?}"));
        Ok(())
    }
}

#[test]
fn a_run_calls_begin_every_step_and_finish_in_order() {
    let scene = Scene::from_toml(SCENE).unwrap().resolve().unwrap();
    let mut world = World::new(&scene).unwrap();
    let mut sink = Calls::default();
    let summary = run_scene(&mut world, &scene, &mut sink, None).unwrap();
    let mut want = vec!["begin".to_string()];
    want.extend((1..=scene.total_steps).map(|k| format!("step {k}")));
    want.push("finish Completed".into());
    assert_eq!(sink.log, want);
    assert_eq!(summary.stopped_at, None);
}

#[test]
fn a_sink_stops_the_run_after_the_step_it_breaks_on() {
    let scene = Scene::from_toml(SCENE).unwrap().resolve().unwrap();
    let mut world = World::new(&scene).unwrap();
    let mut sink = Calls {
        stop_after: Some(7),
        ..Calls::default()
    };
    let summary = run_scene(&mut world, &scene, &mut sink, None).unwrap();
    assert_eq!(sink.log.last().unwrap(), "finish Stopped");
    assert_eq!(sink.log[sink.log.len() - 2], "step 7");
    assert_eq!((summary.stopped_at, summary.steps), (Some(7), 7));
    assert_eq!(world.step_index(), 7);
    // StopWhen: stop once the strain reaches 0.02.
    let mut world = World::new(&scene).unwrap();
    let summary = run_scene(
        &mut world,
        &scene,
        &mut StopWhen(|s: &StepView<'_>| s.strain >= 0.02 - 1e-12),
        None,
    )
    .unwrap();
    assert_eq!(summary.stopped_at, Some(20));
}
