//! Source adapters of the evaluation, each a [`Source`] over another: the injected outages
//! removed from the GNSS input ([`RemoveOutages`]), a tap that sees every sample on its way
//! ([`Tap`]: the sample statistics and the plots' sample series), and the chunks the runs are
//! timed by ([`Chunked`]: [`Step::Held`] samples and a [`Step::BatchEnd`] every `n`, which the
//! driver hands to each estimator as one batch).

use landfix_core::Sample;
use landfix_io::pipeline::{PipelineError, Source, Step};

use crate::outage::{OutageWindow, removed_by_outage};

/// `inner` without the GNSS and DOP samples inside the injected outage windows.
pub struct RemoveOutages<'a, S: ?Sized> {
    inner: &'a mut S,
    windows: &'a [OutageWindow],
}

impl<'a, S: Source + ?Sized> RemoveOutages<'a, S> {
    /// Drop what `windows` remove from `inner`.
    pub fn new(inner: &'a mut S, windows: &'a [OutageWindow]) -> Self {
        Self { inner, windows }
    }
}

impl<S: Source + ?Sized> Source for RemoveOutages<'_, S> {
    fn next_sample(&mut self) -> Result<Option<Sample>, PipelineError> {
        while let Some(s) = self.inner.next_sample()? {
            if !removed_by_outage(&s, self.windows) {
                return Ok(Some(s));
            }
        }
        Ok(None)
    }
}

/// `inner`, calling `f` on every sample it yields, in order.
pub struct Tap<'a, S: ?Sized, F> {
    inner: &'a mut S,
    f: F,
}

impl<'a, S: Source + ?Sized, F: FnMut(&Sample)> Tap<'a, S, F> {
    /// Call `f` on every sample of `inner`.
    pub fn new(inner: &'a mut S, f: F) -> Self {
        Self { inner, f }
    }
}

impl<S: Source + ?Sized, F: FnMut(&Sample)> Source for Tap<'_, S, F> {
    fn next_sample(&mut self) -> Result<Option<Sample>, PipelineError> {
        let s = self.inner.next_sample()?;
        if let Some(s) = &s {
            (self.f)(s);
        }
        Ok(s)
    }
}

/// `inner`'s samples in batches of `n` (the last one shorter): `n` × [`Step::Held`], then
/// [`Step::BatchEnd`].
pub struct Chunked<'a, S: ?Sized> {
    inner: &'a mut S,
    n: usize,
    in_chunk: usize,
    ended: bool,
}

impl<'a, S: Source + ?Sized> Chunked<'a, S> {
    /// Batches of `n` samples (at least 1).
    pub fn new(inner: &'a mut S, n: usize) -> Self {
        Self {
            inner,
            n: n.max(1),
            in_chunk: 0,
            ended: false,
        }
    }
}

impl<S: Source + ?Sized> Source for Chunked<'_, S> {
    fn next_sample(&mut self) -> Result<Option<Sample>, PipelineError> {
        self.inner.next_sample()
    }

    fn next_step(&mut self) -> Result<Step, PipelineError> {
        if self.in_chunk == self.n {
            self.in_chunk = 0;
            return Ok(Step::BatchEnd);
        }
        if !self.ended {
            if let Some(s) = self.inner.next_sample()? {
                self.in_chunk += 1;
                return Ok(Step::Held(s));
            }
            self.ended = true;
        }
        if self.in_chunk > 0 {
            self.in_chunk = 0;
            return Ok(Step::BatchEnd);
        }
        Ok(Step::End)
    }

    fn ended_cleanly(&self) -> bool {
        self.inner.ended_cleanly()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use landfix_core::{GnssFix, OdometerSpeed, SensorData};
    use landfix_io::pipeline::SliceSource;

    fn samples(n: usize) -> Vec<Sample> {
        (0..n)
            .map(|i| {
                let t = i as f64;
                if i % 2 == 0 {
                    Sample::at(t, SensorData::Gnss(GnssFix::position(52.5, 13.4, 40.0)))
                } else {
                    Sample::at(t, SensorData::Odometer(OdometerSpeed { speed_mps: 1.0 }))
                }
            })
            .collect()
    }

    fn steps(src: &mut dyn Source) -> Vec<char> {
        let mut v = Vec::new();
        loop {
            match src.next_step().unwrap() {
                Step::Held(_) => v.push('h'),
                Step::BatchEnd => v.push('|'),
                Step::End => return v,
                Step::Sample(_) | Step::Tick => v.push('?'),
            }
        }
    }

    #[test]
    fn chunks_are_n_held_samples_then_a_batch_end() {
        let s = samples(7);
        let mut src = SliceSource::new(&s);
        let got: String = steps(&mut Chunked::new(&mut src, 3)).into_iter().collect();
        assert_eq!(got, "hhh|hhh|h|");
        let mut src = SliceSource::new(&s[..6]);
        let got: String = steps(&mut Chunked::new(&mut src, 3)).into_iter().collect();
        assert_eq!(got, "hhh|hhh|", "no empty batch at the end");
        let mut src = SliceSource::new(&[]);
        assert!(steps(&mut Chunked::new(&mut src, 3)).is_empty());
    }

    #[test]
    fn outages_remove_gnss_inside_and_the_tap_sees_what_is_left() {
        let s = samples(10);
        let w = [OutageWindow::new(2.0, 4.0, "x")];
        let mut src = SliceSource::new(&s);
        let mut removed = RemoveOutages::new(&mut src, &w);
        let mut seen = Vec::new();
        let mut tap = Tap::new(&mut removed, |s: &Sample| seen.push(s.t_meas_s));
        while tap.next_sample().unwrap().is_some() {}
        // The window is [2, 6): the GNSS samples at 2 and 4 go, the one at 6 stays.
        assert_eq!(seen, [0.0, 1.0, 3.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
        assert!(seen.contains(&3.0), "odometer samples stay");
    }
}
