//! Latency statistics: HdrHistogram-backed durations and exact percentiles of a series.

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

/// Longest duration a histogram holds, ns (60 s); longer values are clamped to it.
const MAX_TRACKABLE_NS: u64 = 60_000_000_000;
/// Three significant digits: 1 µs resolution at 1 ms, 1 ns at 1 µs.
const SIGNIFICANT_DIGITS: u8 = 3;

/// Percentile summary of a duration series, in microseconds. Percentiles follow the
/// nearest-rank definition (the smallest recorded value with at least that fraction of
/// the samples at or below it); HdrHistogram rounds them to 3 significant digits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Percentiles {
    /// Samples.
    pub count: u64,
    /// Smallest, µs.
    pub min: f64,
    /// Mean, µs.
    pub mean: f64,
    /// Median, µs.
    pub p50: f64,
    /// 99th percentile, µs.
    pub p99: f64,
    /// 99.9th percentile, µs.
    pub p999: f64,
    /// Largest, µs.
    pub max: f64,
}

impl Percentiles {
    /// Exact nearest-rank percentiles of `values_us` (µs); NaNs are ignored. All zero
    /// (and `count` 0) for an empty series.
    pub fn of_values(values_us: &[f64]) -> Self {
        let mut v: Vec<f64> = values_us.iter().copied().filter(|x| !x.is_nan()).collect();
        if v.is_empty() {
            return Self::default();
        }
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let rank = |q: f64| -> f64 {
            // ceil(q·n) in 1..=n, as an index.
            let k = ((q * n as f64).ceil() as usize).clamp(1, n);
            v[k - 1]
        };
        Self {
            count: n as u64,
            min: v[0],
            mean: v.iter().sum::<f64>() / n as f64,
            p50: rank(0.50),
            p99: rank(0.99),
            p999: rank(0.999),
            max: v[n - 1],
        }
    }
}

/// A histogram of durations recorded in nanoseconds.
#[derive(Debug, Clone)]
pub struct DurationHistogram {
    hist: Histogram<u64>,
    clamped: u64,
}

impl Default for DurationHistogram {
    fn default() -> Self {
        Self::new()
    }
}

impl DurationHistogram {
    /// An empty histogram for 1 ns … 60 s.
    pub fn new() -> Self {
        // The bounds are constants that HdrHistogram accepts (low ≥ 1, high ≥ 2·low,
        // digits ≤ 5), so this cannot fail.
        let hist = Histogram::new_with_bounds(1, MAX_TRACKABLE_NS, SIGNIFICANT_DIGITS)
            .expect("constant histogram bounds are valid");
        Self { hist, clamped: 0 }
    }

    /// Records one duration. Zero is recorded as 1 ns and values above 60 s as 60 s
    /// (counted in [`Self::clamped`]), so nothing is silently dropped.
    pub fn record_ns(&mut self, ns: u64) {
        if ns > MAX_TRACKABLE_NS {
            self.clamped += 1;
        }
        self.hist.saturating_record(ns.clamp(1, MAX_TRACKABLE_NS));
    }

    /// Samples recorded.
    pub fn len(&self) -> u64 {
        self.hist.len()
    }

    /// True when nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.hist.is_empty()
    }

    /// Samples longer than 60 s that were recorded as 60 s.
    pub fn clamped(&self) -> u64 {
        self.clamped
    }

    /// Forgets every sample.
    pub fn reset(&mut self) {
        self.hist.reset();
        self.clamped = 0;
    }

    /// The percentile summary in µs (all zero when empty).
    pub fn percentiles(&self) -> Percentiles {
        if self.hist.is_empty() {
            return Percentiles::default();
        }
        let us = |ns: u64| ns as f64 / 1e3;
        Percentiles {
            count: self.hist.len(),
            min: us(self.hist.min()),
            mean: self.hist.mean() / 1e3,
            p50: us(self.hist.value_at_quantile(0.50)),
            p99: us(self.hist.value_at_quantile(0.99)),
            p999: us(self.hist.value_at_quantile(0.999)),
            max: us(self.hist.max()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_percentiles_use_nearest_rank() {
        // 1..=1000 µs: the q-quantile by nearest rank is ceil(1000 q).
        let v: Vec<f64> = (1..=1000).rev().map(f64::from).collect();
        let p = Percentiles::of_values(&v);
        assert_eq!(p.count, 1000);
        assert_eq!(
            (p.min, p.p50, p.p99, p.p999, p.max),
            (1.0, 500.0, 990.0, 999.0, 1000.0)
        );
        assert!((p.mean - 500.5).abs() < 1e-12);
        assert_eq!(Percentiles::of_values(&[f64::NAN]).count, 0);
    }

    #[test]
    fn histogram_agrees_with_exact_percentiles_to_its_resolution() {
        let mut h = DurationHistogram::new();
        let values_ns: Vec<u64> = (0..10_000u64).map(|i| 20_000 + (i * 7919) % 50_000).collect();
        for &v in &values_ns {
            h.record_ns(v);
        }
        let exact = Percentiles::of_values(&values_ns.iter().map(|&v| v as f64 / 1e3).collect::<Vec<_>>());
        let approx = h.percentiles();
        for (a, e) in [
            (approx.p50, exact.p50),
            (approx.p99, exact.p99),
            (approx.max, exact.max),
        ] {
            assert!((a - e).abs() <= e * 2e-3, "{a} vs {e}");
        }
        h.record_ns(u64::MAX);
        assert_eq!(h.clamped(), 1);
    }
}
