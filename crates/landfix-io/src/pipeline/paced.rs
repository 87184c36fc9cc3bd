//! Real-time pacing of any [`Source`]: [`Paced`] holds each sample until its time is due on a
//! wall clock, so the sinks see the input at the pace it was recorded, times a speed
//! (`landfix replay --realtime [--speed X]` on a ROS bag, an MCAP recording or a JSON Lines log).
//!
//! The pace is the samples' **arrival** times (`t_arrival_s`: a bag's record / log time, a
//! recording's daemon clock): the sources yield samples in arrival order, so the due times only
//! grow, and a header stamp in 1970 or in the future (a measurement time) can neither stall nor
//! rush the playback. A sample is released when
//! `t_arrival_s − first t_arrival_s ≤ (wall now − wall at the first sample) × speed`;
//! a non-finite arrival time is released at once, and so is everything at speed 0 (no clock is
//! asked: the adapter is then a pass-through). The samples themselves are not touched: the
//! solutions do not depend on the speed, only when the sinks get them.
//!
//! The clock is injected ([`PaceClock`]): [`WallClock`] in use, a fake one in the tests.
//!
//! [`Paced::ticking`] makes the adapter yield a [`Step::Tick`] every so often while it plays
//! (`run --play`): during a gap in the input the sinks still get their ticks (heartbeats, status
//! lines) and a caller that checks a stop flag between steps sees it within one tick period.

use super::{DeviceDecoder, PipelineError, Source, Step};
use landfix_core::{Sample, Solution};
use std::time::{Duration, Instant};

/// The longest single sleep, s (a wait is split so a clock that jumps is noticed).
const MAX_SLEEP_S: f64 = 0.25;
/// A tick this close to due is made now, s.
const TICK_SLACK_S: f64 = 1e-6;

/// The clock a [`Paced`] source waits on.
pub trait PaceClock {
    /// Monotonic time, s (any origin).
    fn now_s(&self) -> f64;
    /// Sleep for `s` seconds (> 0).
    fn sleep_s(&mut self, s: f64);
}

/// The host's monotonic clock and `std::thread::sleep`.
#[derive(Debug, Clone, Copy)]
pub struct WallClock {
    origin: Instant,
}

impl Default for WallClock {
    fn default() -> Self {
        Self {
            origin: Instant::now(),
        }
    }
}

impl PaceClock for WallClock {
    fn now_s(&self) -> f64 {
        self.origin.elapsed().as_secs_f64()
    }

    fn sleep_s(&mut self, s: f64) {
        std::thread::sleep(Duration::from_secs_f64(s));
    }
}

/// A source whose samples are released at the pace of their arrival times × `speed` (see the
/// module documentation). Every other step and query goes to the inner source unchanged.
pub struct Paced<S, C = WallClock> {
    inner: S,
    clock: C,
    speed: f64,
    /// (first arrival time, clock at its release), s.
    start: Option<(f64, f64)>,
    last_t_s: f64,
    max_lag_s: f64,
    /// With [`Paced::ticking`]: the tick period, the clock at the last tick, and the step
    /// held back while a tick went out.
    tick_every_s: Option<f64>,
    last_tick_s: Option<f64>,
    pending: Option<Step>,
}

impl<S: Source> Paced<S> {
    /// Pace `inner` at `speed` on the wall clock (0: no pacing).
    pub fn wall(inner: S, speed: f64) -> Self {
        Self::with_clock(inner, speed, WallClock::default())
    }
}

impl<S: Source, C: PaceClock> Paced<S, C> {
    /// Pace `inner` at `speed` (0 or not finite and positive: no pacing) on `clock`.
    pub fn with_clock(inner: S, speed: f64, clock: C) -> Self {
        Self {
            inner,
            clock,
            speed: if speed.is_finite() && speed > 0.0 {
                speed
            } else {
                0.0
            },
            start: None,
            last_t_s: f64::NAN,
            max_lag_s: 0.0,
            tick_every_s: None,
            last_tick_s: None,
            pending: None,
        }
    }

    /// Yield a [`Step::Tick`] every `every_s` (> 0) of the clock while paced (speed > 0; the
    /// samples and their release times are unchanged): a wait for a sample is slept in pieces
    /// that end at the next tick. Without (the default) no tick is made and a wait is one sleep.
    pub fn ticking(mut self, every_s: f64) -> Self {
        self.tick_every_s = (every_s.is_finite() && every_s > 0.0).then_some(every_s);
        self
    }

    /// The inner source.
    pub fn inner(&self) -> &S {
        &self.inner
    }

    /// The inner source, given back.
    pub fn into_inner(self) -> S {
        self.inner
    }

    /// Whether samples are paced (speed > 0).
    pub fn is_paced(&self) -> bool {
        self.speed > 0.0
    }

    /// Input time played: the last paced arrival time − the first, s (0 before two samples).
    pub fn played_s(&self) -> f64 {
        match self.start {
            Some((t0, _)) if self.last_t_s.is_finite() => self.last_t_s - t0,
            _ => 0.0,
        }
    }

    /// The largest delay of a release past its due time, s (the estimator or the sinks slower
    /// than the input, or the sleep's jitter).
    pub fn max_lag_s(&self) -> f64 {
        self.max_lag_s
    }

    /// When `s` is due on the clock (`None`: at once — unpaced, or no finite arrival time).
    fn due_s(&mut self, s: &Sample) -> Option<f64> {
        let t = s.t_arrival_s;
        if self.speed <= 0.0 || !t.is_finite() {
            return None;
        }
        let (t0, wall0) = *self.start.get_or_insert((t, self.clock.now_s()));
        self.last_t_s = self.last_t_s.max(t);
        Some(wall0 + (t - t0).max(0.0) / self.speed)
    }

    /// Wait until `s` is due.
    fn hold(&mut self, s: &Sample) {
        let Some(due) = self.due_s(s) else {
            return;
        };
        while !self.due_after_sleep(due, MAX_SLEEP_S) {}
    }

    /// Sleep toward `due` for at most `max_s`; whether it is due now (the lag noted).
    fn due_after_sleep(&mut self, due: f64, max_s: f64) -> bool {
        let now = self.clock.now_s();
        if now >= due {
            self.max_lag_s = self.max_lag_s.max(now - due);
            return true;
        }
        self.clock.sleep_s((due - now).min(max_s));
        false
    }

    /// [`Source::next_step`] with ticks every `every_s`: a step is held back while a tick is
    /// due or its sample is not.
    fn ticking_step(&mut self, every_s: f64) -> Result<Step, PipelineError> {
        loop {
            let step = match self.pending.take() {
                Some(step) => step,
                None => self.inner.next_step()?,
            };
            let now = self.clock.now_s();
            let last = *self.last_tick_s.get_or_insert(now);
            // A tick within a microsecond of due is due: no sleep shorter than the clock's
            // resolution at its magnitude (the clock would not move).
            if now - last >= every_s - TICK_SLACK_S {
                self.last_tick_s = Some(now);
                self.pending = Some(step);
                return Ok(Step::Tick);
            }
            if let Step::Sample(s) | Step::Held(s) = &step
                && let Some(due) = self.due_s(s)
                && !self.due_after_sleep(due, (every_s - (now - last)).min(MAX_SLEEP_S))
            {
                self.pending = Some(step);
                continue;
            }
            return Ok(step);
        }
    }
}

impl<S: Source, C: PaceClock> Source for Paced<S, C> {
    fn next_sample(&mut self) -> Result<Option<Sample>, PipelineError> {
        let s = self.inner.next_sample()?;
        if let Some(s) = &s {
            self.hold(s);
        }
        Ok(s)
    }

    fn next_step(&mut self) -> Result<Step, PipelineError> {
        if let Some(every_s) = self.tick_every_s.filter(|_| self.is_paced()) {
            return self.ticking_step(every_s);
        }
        let step = self.inner.next_step()?;
        if let Step::Sample(s) | Step::Held(s) = &step {
            self.hold(s);
        }
        Ok(step)
    }

    fn annotate(&mut self, sols: &mut [Solution]) {
        self.inner.annotate(sols);
    }

    fn ended_cleanly(&self) -> bool {
        self.inner.ended_cleanly()
    }

    fn device(&self) -> Option<&DeviceDecoder> {
        self.inner.device()
    }

    fn consumed(&self) -> &[u32] {
        self.inner.consumed()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::{Collect, Sink, SliceSource};
    use landfix_core::{GnssFix, OdometerSpeed, SensorData};
    use std::cell::Cell;
    use std::rc::Rc;

    /// The default engine's solutions of a source.
    fn solve(src: &mut dyn Source) -> Vec<landfix_core::Solution> {
        let cfg = landfix_core::config::Config::default();
        let sols = Collect::default();
        let mut sinks: Vec<Box<dyn Sink>> = vec![Box::new(sols.clone())];
        let mut engine = landfix_core::engine::Engine::new(&cfg).unwrap();
        crate::pipeline::run(src, &mut engine, &mut sinks).unwrap();
        sols.take()
    }

    /// A clock that moves only when slept on, its time shared with the test.
    #[derive(Clone, Default)]
    struct FakeClock {
        now_s: Rc<Cell<f64>>,
        sleeps: Rc<Cell<u32>>,
    }

    impl PaceClock for FakeClock {
        fn now_s(&self) -> f64 {
            self.now_s.get()
        }
        fn sleep_s(&mut self, s: f64) {
            assert!(s > 0.0, "slept {s} s");
            self.now_s.set(self.now_s.get() + s);
            self.sleeps.set(self.sleeps.get() + 1);
        }
    }

    fn odo(t_arrival_s: f64) -> Sample {
        Sample {
            t_meas_s: t_arrival_s - 0.01,
            t_arrival_s,
            data: SensorData::Odometer(OdometerSpeed { speed_mps: 1.0 }),
        }
    }

    /// The clock's time at each sample's release.
    fn releases(samples: &[Sample], speed: f64, clock: &FakeClock) -> Vec<f64> {
        let mut p = Paced::with_clock(SliceSource::new(samples), speed, clock.clone());
        let mut out = Vec::new();
        while let Step::Sample(_) = p.next_step().unwrap() {
            out.push(clock.now_s());
        }
        out
    }

    #[test]
    fn each_sample_is_released_when_its_arrival_time_is_due_at_the_speed() {
        // Starting at 10 s on the clock; arrivals from 100 s, one of them late (back in time)
        // and one not finite: both released at once.
        let t = [100.0, 100.1, 100.25, 100.25, 100.2, f64::NAN, 101.0, 103.0];
        let samples: Vec<Sample> = t.iter().map(|&t| odo(t)).collect();
        let clock = FakeClock::default();
        clock.now_s.set(10.0);
        let got = releases(&samples, 2.0, &clock);
        let want = [10.0, 10.05, 10.125, 10.125, 10.125, 10.125, 10.5, 11.5];
        for (g, w) in got.iter().zip(&want) {
            assert!((g - w).abs() < 1e-9, "released at {got:?}, due {want:?}");
        }
        assert_eq!(got.len(), want.len());
        // Waits of 0.05, 0.075, 0.375 and 1 s, split into sleeps of at most 0.25 s: 8 sleeps
        // at least (more only if a float step leaves a sliver).
        assert!(clock.sleeps.get() >= 8, "{} sleeps", clock.sleeps.get());
        assert!(clock.sleeps.get() <= 12, "{} sleeps", clock.sleeps.get());
    }

    #[test]
    fn speed_zero_never_waits_and_pacing_leaves_the_solutions_unchanged() {
        let mut samples: Vec<Sample> = Vec::new();
        for k in 0..50 {
            let t = k as f64 * 0.1;
            samples.push(odo(t));
            if k % 10 == 0 {
                let fix = GnssFix::position(52.5, 13.4 + 1e-6 * k as f64, 40.0);
                samples.push(Sample::at(t, SensorData::Gnss(fix)));
            }
        }
        let clock = FakeClock::default();
        assert!(releases(&samples, 0.0, &clock).iter().all(|&t| t == 0.0));
        assert_eq!(clock.sleeps.get(), 0);
        let plain = solve(&mut SliceSource::new(&samples));
        let mut paced = Paced::with_clock(SliceSource::new(&samples), 3.0, clock.clone());
        let paced_sols = solve(&mut paced);
        assert!(!plain.is_empty());
        assert_eq!(plain, paced_sols);
        assert!(
            (clock.now_s() - 4.9 / 3.0).abs() < 1e-9,
            "{}",
            clock.now_s()
        );
        assert!((paced.played_s() - 4.9).abs() < 1e-9);
    }

    /// Ticking at 0.1 s: a tick every 0.1 s of the clock, through a 2 s gap in the input too (no
    /// step is more than 0.1 s after the one before, so a stop flag checked between steps is
    /// seen within 0.1 s); the
    /// samples are released at the times they are without ticks, and the solutions through the
    /// driver are the same.
    #[test]
    fn ticking_fills_a_gap_with_ticks_and_releases_on_time() {
        let mut samples: Vec<Sample> = Vec::new();
        for k in 0..40 {
            // 0.1 s spacing with no input from 1.0 s to 3.0 s.
            let t = 100.0 + k as f64 * 0.1 + if k >= 10 { 2.0 } else { 0.0 };
            samples.push(odo(t));
            if k % 10 == 0 {
                let fix = GnssFix::position(52.5, 13.4 + 1e-6 * k as f64, 40.0);
                samples.push(Sample::at(t - 0.01, SensorData::Gnss(fix)));
            }
        }
        let plain_clock = FakeClock::default();
        plain_clock.now_s.set(10.0);
        let want = releases(&samples, 1.0, &plain_clock);
        let clock = FakeClock::default();
        clock.now_s.set(10.0);
        let mut p = Paced::with_clock(SliceSource::new(&samples), 1.0, clock.clone()).ticking(0.1);
        let (mut got, mut ticks, mut last_s, mut max_step_s) = (Vec::new(), 0, 10.0, 0.0_f64);
        loop {
            let step = p.next_step().unwrap();
            let now = clock.now_s();
            max_step_s = max_step_s.max(now - last_s);
            last_s = now;
            match step {
                Step::Sample(_) => got.push(now),
                Step::Tick => ticks += 1,
                Step::End => break,
                Step::Held(_) | Step::BatchEnd => unreachable!(),
            }
        }
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(&want) {
            assert!((g - w).abs() < 1e-9, "released at {g}, due {w}");
        }
        // 5.9 s of input from 10.0 s on the clock: a tick every 0.1 s, 58 or 59 of them (a
        // float step may put one just before the end); no step more than 0.1 s after the last.
        assert!((58..=59).contains(&ticks), "{ticks} ticks");
        assert!(max_step_s <= 0.1 + 1e-9, "{max_step_s} s between steps");
        let plain = solve(&mut SliceSource::new(&samples));
        let ticked = solve(
            &mut Paced::with_clock(SliceSource::new(&samples), 1.0, FakeClock::default())
                .ticking(0.1),
        );
        assert!(!plain.is_empty());
        assert_eq!(plain, ticked);
    }

    /// On the real clock: 0.2 s of input at speed 1 and 0.8 s at speed 4 each take 0.2 s of
    /// wall time. Never early (a release waits for its due time); late by at most 0.25 s (the
    /// sleeps' jitter on a loaded 2-core machine is milliseconds; the bound only catches a
    /// pacing that is off by a factor).
    #[test]
    fn real_clock_plays_at_the_recorded_pace() {
        for (span_s, speed) in [(0.2, 1.0), (0.8, 4.0)] {
            let samples: Vec<Sample> = (0..=10)
                .map(|k| odo(5.0 + span_s * k as f64 / 10.0))
                .collect();
            let started = Instant::now();
            let mut p = Paced::wall(SliceSource::new(&samples), speed);
            while p.next_sample().unwrap().is_some() {}
            let wall_s = started.elapsed().as_secs_f64();
            let due_s = span_s / speed;
            eprintln!(
                "speed {speed}: {span_s} s of input in {wall_s:.4} s (due {due_s} s, pace error {:+.2} ms, largest lag {:.2} ms)",
                (wall_s - due_s) * 1e3,
                p.max_lag_s() * 1e3
            );
            assert!(wall_s >= due_s - 1e-9, "early: {wall_s} s < {due_s} s");
            assert!(wall_s < due_s + 0.25, "late: {wall_s} s for {due_s} s");
        }
    }
}
