//! The driver's tests: what a hand loop gives, batches, branches.

use super::*;
use landfix_core::config::Config;
use landfix_core::{GnssFix, OdometerSpeed, SensorData};

/// Keeps what it is given, in batches.
struct Keep(std::rc::Rc<std::cell::RefCell<Vec<Vec<Solution>>>>);

impl Sink for Keep {
    fn write(&mut self, sols: &[Solution], _: &BatchContext<'_>) -> Result<(), PipelineError> {
        self.0.borrow_mut().push(sols.to_vec());
        Ok(())
    }
    fn finish(self: Box<Self>) -> Result<(), PipelineError> {
        Ok(())
    }
}

fn drive() -> Vec<Sample> {
    let mut v = Vec::new();
    for i in 0..100 {
        let t = i as f64 * 0.05;
        v.push(Sample::at(
            t,
            SensorData::Odometer(OdometerSpeed { speed_mps: 2.0 }),
        ));
        if i % 20 == 0 {
            let fix = GnssFix::position(52.5, 13.4 + 1e-6 * i as f64, 40.0);
            v.push(Sample::at(t, SensorData::Gnss(fix)));
        }
    }
    v
}

#[test]
fn the_driver_gives_every_sink_what_a_hand_loop_gives() {
    let samples = drive();
    let mut engine = Engine::new(&Config::default()).unwrap();
    let (mut by_hand, mut sols) = (Vec::new(), Vec::new());
    for s in &samples {
        engine.push(*s, &mut sols);
        by_hand.append(&mut sols);
    }
    engine.finish(&mut sols);
    by_hand.append(&mut sols);
    assert!(!by_hand.is_empty());

    let (a, b) = (Default::default(), Default::default());
    let mut sinks: Vec<Box<dyn Sink>> = vec![
        Box::new(Keep(std::rc::Rc::clone(&a))),
        Box::new(Batched::new(vec![Box::new(Keep(std::rc::Rc::clone(&b)))])),
    ];
    let mut engine = Engine::new(&Config::default()).unwrap();
    let stats = run(&mut SliceSource::new(&samples), &mut engine, &mut sinks).unwrap();
    finish_all(sinks).unwrap();
    assert_eq!(stats.samples, samples.len() as u64);
    assert_eq!(stats.solutions, by_hand.len() as u64);
    let streamed: Vec<Solution> = a.borrow().iter().flatten().copied().collect();
    assert_eq!(streamed, by_hand);
    let batches = b.borrow();
    assert_eq!(batches.len(), 1, "Batched hands over one batch");
    assert_eq!(batches[0], by_hand);
}

/// A batching source: the samples in batches of `per`, a tick after each batch.
struct Batches {
    samples: Vec<Sample>,
    pos: usize,
    per: usize,
    then: Option<Step>,
    order: Vec<u32>,
}

impl Source for Batches {
    fn next_sample(&mut self) -> Result<Option<Sample>, PipelineError> {
        unreachable!("the driver asks for steps")
    }
    fn next_step(&mut self) -> Result<Step, PipelineError> {
        if let Some(s) = self.then.take() {
            return Ok(s);
        }
        let Some(s) = self.samples.get(self.pos).copied() else {
            return Ok(Step::End);
        };
        if self.pos.is_multiple_of(self.per) {
            self.order.clear();
        }
        self.pos += 1;
        self.order.push(self.pos as u32);
        if self.pos.is_multiple_of(self.per) || self.pos == self.samples.len() {
            self.then = Some(Step::BatchEnd);
        }
        Ok(Step::Held(s))
    }
    fn consumed(&self) -> &[u32] {
        &self.order
    }
}

/// Logs the calls it gets: ("consumed", n reads), ("write", n solutions), ("tick", 0).
struct Log(std::rc::Rc<std::cell::RefCell<Vec<(&'static str, usize)>>>);

impl Sink for Log {
    fn write(&mut self, sols: &[Solution], _: &BatchContext<'_>) -> Result<(), PipelineError> {
        self.0.borrow_mut().push(("write", sols.len()));
        Ok(())
    }
    fn consumed(&mut self, ctx: &BatchContext<'_>) -> Result<(), PipelineError> {
        self.0.borrow_mut().push(("consumed", ctx.consumed.len()));
        Ok(())
    }
    fn tick(&mut self, _: &BatchContext<'_>) -> Result<(), PipelineError> {
        self.0.borrow_mut().push(("tick", 0));
        Ok(())
    }
    fn finish(self: Box<Self>) -> Result<(), PipelineError> {
        Ok(())
    }
}

/// An engine that notes the batch sizes it is given.
struct Counting {
    engine: Engine,
    batches: Vec<usize>,
}

impl Estimate for Counting {
    fn push(&mut self, s: &Sample, out: &mut Vec<Solution>) {
        self.engine.push_ref(s, out);
    }
    fn push_batch(&mut self, batch: &[Sample], out: &mut Vec<Solution>) {
        self.batches.push(batch.len());
        batch.iter().for_each(|s| self.engine.push_ref(s, out));
    }
    fn finish(&mut self, out: &mut Vec<Solution>) {
        self.engine.finish(out);
    }
}

#[test]
fn every_branch_gets_every_sample_and_a_batch_as_one_push() {
    let samples = drive();
    // Two estimators that differ: the default, and extended mode at half the output rate.
    let mut other = Config {
        mode: landfix_core::config::Mode::Extended,
        ..Default::default()
    };
    other.engine.output_rate_hz /= 2.0;
    let configs = [Config::default(), other];
    let by_hand: Vec<Vec<Solution>> = configs
        .iter()
        .map(|c| landfix_core::engine::run(c, samples.iter()).unwrap())
        .collect();
    assert_ne!(by_hand[0], by_hand[1], "the two estimators differ");

    let mut est: Vec<Counting> = configs
        .iter()
        .map(|c| Counting {
            engine: Engine::new(c).unwrap(),
            batches: Vec::new(),
        })
        .collect();
    let kept: [Collect; 2] = Default::default();
    let mut sinks: Vec<Vec<Box<dyn Sink>>> = kept
        .iter()
        .map(|k| vec![Box::new(k.clone()) as Box<dyn Sink>])
        .collect();
    let mut branches: Vec<Branch<'_, '_>> = est
        .iter_mut()
        .zip(sinks.iter_mut())
        .map(|(e, s)| Branch {
            estimator: e,
            sinks: s,
        })
        .collect();
    let mut src = Batches {
        samples: samples.clone(),
        pos: 0,
        per: 7,
        then: None,
        order: Vec::new(),
    };
    let stats = run_branches(&mut src, &mut branches).unwrap();
    drop(branches);
    assert_eq!(stats.samples, samples.len() as u64);
    let total: usize = by_hand.iter().map(Vec::len).sum();
    assert_eq!(stats.solutions, total as u64);
    let mut sizes = vec![7; samples.len() / 7];
    sizes.extend((!samples.len().is_multiple_of(7)).then_some(samples.len() % 7));
    for ((k, e), h) in kept.iter().zip(&est).zip(&by_hand) {
        assert_eq!(&k.take(), h, "a branch gives what its engine gives alone");
        assert_eq!(e.batches, sizes, "one push per batch");
    }
}

#[test]
fn a_batching_source_delivers_once_per_batch_after_its_order() {
    let samples = drive();
    let mut engine = Engine::new(&Config::default()).unwrap();
    let mut sols = Vec::new();
    let mut by_hand = Vec::new();
    for s in &samples {
        engine.push(*s, &mut sols);
    }
    by_hand.append(&mut sols);
    engine.finish(&mut sols);
    by_hand.append(&mut sols);

    let (a, log) = (Default::default(), Default::default());
    let mut sinks: Vec<Box<dyn Sink>> = vec![
        Box::new(Keep(std::rc::Rc::clone(&a))),
        Box::new(Log(std::rc::Rc::clone(&log))),
    ];
    let mut src = Batches {
        samples: samples.clone(),
        pos: 0,
        per: 7,
        then: Some(Step::Tick),
        order: Vec::new(),
    };
    let mut engine = Engine::new(&Config::default()).unwrap();
    run(&mut src, &mut engine, &mut sinks).unwrap();
    let streamed: Vec<Solution> = a.borrow().iter().flatten().copied().collect();
    assert_eq!(streamed, by_hand, "batching changes no solution");
    let log = log.borrow();
    assert_eq!(log[0], ("tick", 0));
    let batches = samples.len().div_ceil(7);
    assert_eq!(log.iter().filter(|e| e.0 == "consumed").count(), batches);
    for (i, e) in log.iter().enumerate() {
        if e.0 == "write" && i + 1 < log.len() {
            assert_eq!(log[i - 1].0, "consumed", "a batch's order comes first");
        }
    }
}
