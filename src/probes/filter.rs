//! Consumes a probe's readings in time order and produces their trailing
//! moving average over a window of `w` seconds, time-weighted: the mean of
//! the readings joined by straight lines over `[t - w, t]` (over
//! `[t_first, t]` while the run is younger than the window; the reading
//! itself at the first). Time-weighted rather than per reading because the
//! readings are as uneven as the steps when a scene reads after every step,
//! and the steps shorten in an impact, where a per-reading mean would weigh
//! the impact more.
//!
//! The average depends only on the readings within the window (and the
//! one before it), so replaying a probes file's rows gives the state the
//! run had: that is how a resumed run carries on its filters.

use std::collections::VecDeque;

/// The trailing moving average of one probe.
#[derive(Clone, Debug, PartialEq)]
pub struct MovingAverage {
    /// The window (s), > 0.
    window: f64,
    /// The readings `(t, value)` in time order: those within the window of
    /// the newest, and the one before them (the window's start lies
    /// between it and the next).
    readings: VecDeque<(f64, f64)>,
}

impl MovingAverage {
    /// An average over `window` seconds (> 0) of no readings yet.
    pub fn new(window: f64) -> Self {
        debug_assert!(window > 0.0);
        MovingAverage {
            window,
            readings: VecDeque::new(),
        }
    }

    /// Adds the reading `value` at time `t` (s), later than the last.
    pub fn add(&mut self, t: f64, value: f64) {
        self.readings.push_back((t, value));
        let start = t - self.window;
        while self.readings.len() > 2 && self.readings[1].0 <= start {
            self.readings.pop_front();
        }
    }

    /// The average over the window ending at the newest reading; 0 with
    /// none.
    pub fn value(&self) -> f64 {
        let Some(&(t, newest)) = self.readings.back() else {
            return 0.0;
        };
        let first = self.readings[0].0;
        let start = (t - self.window).max(first);
        if t <= start {
            return newest;
        }
        let mut integral = 0.0;
        for (&(t0, v0), &(t1, v1)) in self.readings.iter().zip(self.readings.iter().skip(1)) {
            if t1 <= start {
                continue;
            }
            let a = t0.max(start);
            let at = |s: f64| v0 + (v1 - v0) * (s - t0) / (t1 - t0);
            integral += 0.5 * (at(a) + v1) * (t1 - a);
        }
        integral / (t - start)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_average_of_a_line_is_its_value_mid_window() {
        let mut f = MovingAverage::new(0.01);
        for k in 0..=100 {
            let t = k as f64 * 0.001;
            f.add(t, 2.0 * t);
        }
        assert!((f.value() - 2.0 * 0.095).abs() < 1e-12, "{}", f.value());
    }

    #[test]
    fn uneven_readings_count_by_the_time_they_cover() {
        let mut f = MovingAverage::new(1.0);
        f.add(0.0, 0.0);
        f.add(0.9, 0.0);
        for k in 1..=10 {
            f.add(0.9 + k as f64 * 0.01, 10.0);
        }
        // 0 until 0.9, a ramp to 10 over 0.01, then 10 until 1.0.
        let expected = (0.5 * 10.0 * 0.01 + 10.0 * 0.09) / 1.0;
        assert!((f.value() - expected).abs() < 1e-9, "{}", f.value());
    }

    #[test]
    fn the_first_reading_is_its_own_average() {
        let mut f = MovingAverage::new(0.005);
        assert_eq!(f.value(), 0.0);
        f.add(0.0, 7.0);
        assert_eq!(f.value(), 7.0);
    }
}
