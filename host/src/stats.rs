//! Monte Carlo estimates: mean, standard error and a 95 % confidence interval.
//!
//! Per-run values are reduced in run-index order, always with the same
//! sequence of floating-point operations, so an estimate is bit-identical
//! whatever the thread count or the order in which runs finished. The
//! interval is Student's t (`mean +- t(0.975, n - 1) * se`), with the
//! quantile computed from the regularised incomplete beta function through
//! `libm`, so it is the same on every platform.

/// A Monte Carlo estimate of one quantity from `n` runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// Mean over runs.
    pub mean: f64,
    /// Standard error of the mean: sample standard deviation / sqrt(n)
    /// (NaN for a single run).
    pub std_error: f64,
    /// Lower end of the 95 % confidence interval (NaN for a single run).
    pub ci_low: f64,
    /// Upper end of the 95 % confidence interval (NaN for a single run).
    pub ci_high: f64,
    /// Number of runs.
    pub n: usize,
}

/// Estimates the mean of `values` (in run-index order) with its 95 % CI.
/// `t975` is [`t_quantile_975`] of `values.len() - 1` degrees of freedom
/// (passed in so that a curve computes it once).
///
/// Two passes of a [`TwoPass`] over the values: the one implementation,
/// so that a reduce that streams its values (`stopgo merge` of a batch too
/// big to hold) gets the same bits as one that holds them.
pub fn estimate(values: &[f64], t975: f64) -> Estimate {
    let mut acc = TwoPass::new();
    for &v in values {
        acc.add(v);
    }
    acc.second_pass();
    for &v in values {
        acc.add_deviation(v);
    }
    acc.estimate(t975)
}

/// An [`estimate`] fed one value at a time, over two passes in the same
/// (run-index) order: [`add`](Self::add) every value, then
/// [`second_pass`](Self::second_pass), then
/// [`add_deviation`](Self::add_deviation) every value again. The sums are
/// sequential folds from `-0.0` (the neutral element of `f64` addition,
/// as `Iterator::sum` starts), so the result does not depend on how the
/// values were stored, only on their order.
#[derive(Clone, Copy, Debug)]
pub struct TwoPass {
    sum: f64,
    n: usize,
    mean: f64,
    ss: f64,
    deviations: usize,
}

impl Default for TwoPass {
    fn default() -> Self {
        Self::new()
    }
}

impl TwoPass {
    /// No values yet.
    pub const fn new() -> Self {
        Self {
            sum: -0.0,
            n: 0,
            mean: f64::NAN,
            ss: -0.0,
            deviations: 0,
        }
    }

    /// First pass: one more value.
    pub fn add(&mut self, v: f64) {
        self.sum += v;
        self.n += 1;
    }

    /// Ends the first pass: the mean is known.
    pub fn second_pass(&mut self) {
        self.mean = self.sum / self.n as f64;
    }

    /// Second pass: one more value, in the same order as the first (a
    /// two-pass sample variance: no cancellation).
    pub fn add_deviation(&mut self, v: f64) {
        let d = v - self.mean;
        self.ss += d * d;
        self.deviations += 1;
    }

    /// Values added in the first pass.
    pub fn n(&self) -> usize {
        self.n
    }

    /// The estimate, once both passes are done.
    pub fn estimate(&self, t975: f64) -> Estimate {
        debug_assert_eq!(self.deviations, self.n, "both passes see every value");
        let (n, mean) = (self.n, self.mean);
        if n < 2 {
            return Estimate {
                mean,
                std_error: f64::NAN,
                ci_low: f64::NAN,
                ci_high: f64::NAN,
                n,
            };
        }
        let std_error = libm::sqrt(self.ss / (n - 1) as f64 / n as f64);
        Estimate {
            mean,
            std_error,
            ci_low: mean - t975 * std_error,
            ci_high: mean + t975 * std_error,
            n,
        }
    }
}

/// The 0.975 quantile of Student's t with `df` degrees of freedom (NaN for
/// `df = 0`), to about 1e-12 relative: bisection on the CDF.
pub fn t_quantile_975(df: usize) -> f64 {
    if df == 0 {
        return f64::NAN;
    }
    let nu = df as f64;
    // Upper tail P(T > t) = I_{nu / (nu + t^2)}(nu / 2, 1 / 2) / 2.
    let upper = |t: f64| 0.5 * incomplete_beta(nu / (nu + t * t), 0.5 * nu, 0.5);
    let (mut lo, mut hi) = (0.0_f64, 1.0e3_f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if upper(mid) > 0.025 {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-14 * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// Regularised incomplete beta function `I_x(a, b)` (continued fraction,
/// Numerical Recipes' `betai`).
fn incomplete_beta(x: f64, a: f64, b: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_front = libm::lgamma(a + b) - libm::lgamma(a) - libm::lgamma(b)
        + a * libm::log(x)
        + b * libm::log(1.0 - x);
    let front = libm::exp(ln_front);
    if x < (a + 1.0) / (a + b + 2.0) {
        front * beta_continued_fraction(x, a, b) / a
    } else {
        1.0 - front * beta_continued_fraction(1.0 - x, b, a) / b
    }
}

fn beta_continued_fraction(x: f64, a: f64, b: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    if d.abs() < TINY {
        d = TINY;
    }
    d = 1.0 / d;
    let mut h = d;
    for m in 1..=300 {
        let m = m as f64;
        let m2 = 2.0 * m;
        let aa = m * (b - m) * x / ((qam + m2) * (a + m2));
        d = 1.0 + aa * d;
        if d.abs() < TINY {
            d = TINY;
        }
        c = 1.0 + aa / c;
        if c.abs() < TINY {
            c = TINY;
        }
        d = 1.0 / d;
        h *= d * c;
        let aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
        d = 1.0 + aa * d;
        if d.abs() < TINY {
            d = TINY;
        }
        c = 1.0 + aa / c;
        if c.abs() < TINY {
            c = TINY;
        }
        d = 1.0 / d;
        let del = d * c;
        h *= del;
        if (del - 1.0).abs() < 1e-15 {
            break;
        }
    }
    h
}

/// km/h per m/s.
pub const KMH_PER_MS: f64 = 3.6;

/// The wave speed Sugiyama et al. (2008) observed on a real ring (22 cars
/// on 230 m): about -20 km/h (docs/model.md §7.1).
pub const SUGIYAMA_WAVE_KMH: f64 = -20.0;

/// The wave speed of one arm's runs beside the two anchors of
/// docs/model.md §7.1, all in km/h relative to the road (negative:
/// upstream).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WaveSummary {
    /// Mean and 95 % CI over the runs that had a wave to measure (`None`
    /// when none had).
    pub estimate: Option<Estimate>,
    /// Runs with a wave to measure.
    pub runs_with_wave: usize,
    /// Runs in all.
    pub runs: usize,
    /// Newell's prediction in congestion, `-s_j / tau`.
    pub newell_kmh: f64,
    /// Sugiyama et al.'s observation, [`SUGIYAMA_WAVE_KMH`].
    pub sugiyama_kmh: f64,
}

impl WaveSummary {
    /// One line for a terminal or a table cell.
    pub fn text(&self) -> String {
        let measured = match self.estimate {
            Some(e) if e.n > 1 => format!(
                "{:.1} km/h (95 % CI {:.1} to {:.1})",
                e.mean, e.ci_low, e.ci_high
            ),
            Some(e) => format!("{:.1} km/h", e.mean),
            None => "none".to_string(),
        };
        format!(
            "wave speed {measured}, {} of {} runs with a wave; Newell -s_j/tau = {:.1} km/h, \
             Sugiyama et al. 2008 observed about {:.0} km/h",
            self.runs_with_wave, self.runs, self.newell_kmh, self.sugiyama_kmh
        )
    }
}

/// The [`WaveSummary`] of runs whose wave speeds (m/s, `None` where a run
/// had no wave) are `speeds`, in run-index order, on a road with jam
/// spacing `jam_spacing` (m) and time gap `time_gap` (s).
pub fn wave_summary(speeds: &[Option<f64>], jam_spacing: f64, time_gap: f64) -> WaveSummary {
    let kmh: Vec<f64> = speeds.iter().flatten().map(|v| v * KMH_PER_MS).collect();
    let estimate =
        (!kmh.is_empty()).then(|| estimate(&kmh, t_quantile_975(kmh.len().saturating_sub(1))));
    WaveSummary {
        estimate,
        runs_with_wave: kmh.len(),
        runs: speeds.len(),
        newell_kmh: -jam_spacing / time_gap * KMH_PER_MS,
        sugiyama_kmh: SUGIYAMA_WAVE_KMH,
    }
}

/// The [`WaveSummary`] of every arm of a batch (`results` by arm, then run
/// index), with each arm's own jam spacing and time gap: what `mc` prints
/// and what `paper`'s summary table can show.
pub fn wave_summaries(
    plan: &crate::plan::Plan,
    results: &[Vec<crate::simulate::RunResult>],
) -> Vec<WaveSummary> {
    results
        .iter()
        .enumerate()
        .map(|(arm, runs)| {
            let p = plan.setting(arm).params;
            let speeds: Vec<Option<f64>> = runs.iter().map(|r| r.wave_speed).collect();
            wave_summary(&speeds, p.jam_spacing, p.time_gap)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn t_quantiles_match_tables() {
        // Reference values from mpmath at 30 digits (root of the regularised
        // incomplete beta), rounded to 12 decimals.
        for (df, t) in [
            (1, 12.706_204_736_175),
            (2, 4.302_652_729_749),
            (3, 3.182_446_305_284),
            (9, 2.262_157_162_798),
            (99, 1.984_216_951_586),
            (499, 1.964_729_390_988),
        ] {
            let q = t_quantile_975(df);
            assert!((q - t).abs() < 1e-11, "df {df}: {q} vs {t}");
        }
        assert!(t_quantile_975(0).is_nan());
    }

    /// The formula `estimate` had before it was built on `TwoPass`, with
    /// `Iterator::sum`: the outputs (snapshots, golden CSVs) were made by
    /// it, so the two must agree to the bit.
    fn iterator_estimate(values: &[f64], t975: f64) -> [u64; 4] {
        let n = values.len();
        let mean = values.iter().sum::<f64>() / n as f64;
        let ss: f64 = values.iter().map(|&v| (v - mean) * (v - mean)).sum();
        let se = libm::sqrt(ss / (n - 1) as f64 / n as f64);
        [mean, se, mean - t975 * se, mean + t975 * se].map(f64::to_bits)
    }

    #[test]
    fn two_pass_matches_the_iterator_sums_to_the_bit() {
        // A fixed xorshift stream of values over many magnitudes, where any
        // other order or grouping of the additions would round differently.
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        for n in [2usize, 3, 10, 257, 1000] {
            let values: Vec<f64> = (0..n)
                .map(|i| next() * 10f64.powi((i % 9) as i32 - 4))
                .collect();
            let t = t_quantile_975(n - 1);
            let e = estimate(&values, t);
            let got = [e.mean, e.std_error, e.ci_low, e.ci_high].map(f64::to_bits);
            assert_eq!(got, iterator_estimate(&values, t), "n = {n}");
        }
        // Signed zeros: the sums start at -0.0 as `Iterator::sum` does.
        let zeros = [-0.0, -0.0];
        let e = estimate(&zeros, 1.0);
        assert_eq!(e.mean.to_bits(), iterator_estimate(&zeros, 1.0)[0]);
        assert!(e.mean.is_sign_negative());
    }

    #[test]
    fn estimate_of_known_values() {
        let e = estimate(&[1.0, 2.0, 3.0, 4.0], t_quantile_975(3));
        assert_eq!(e.mean, 2.5);
        // Sample variance 5/3, se = sqrt(5/12).
        assert!((e.std_error - (5.0f64 / 12.0).sqrt()).abs() < 1e-15);
        assert!((e.ci_high - e.mean - 3.182_446_305 * e.std_error).abs() < 1e-8);
        let single = estimate(&[7.0], f64::NAN);
        assert_eq!(single.mean, 7.0);
        assert!(single.std_error.is_nan());
    }

    #[test]
    fn wave_summary_in_kmh_beside_the_anchors() {
        let w = wave_summary(&[Some(-5.0), None, Some(-5.5)], 7.5, 1.5);
        assert_eq!((w.runs_with_wave, w.runs), (2, 3));
        let e = w.estimate.unwrap();
        // (-18 - 19.8) / 2 km/h; sample sd 1.8/sqrt(2), se 0.9; t(0.975, 1).
        assert!((e.mean + 18.9).abs() < 1e-12, "{}", e.mean);
        assert!((e.std_error - 0.9).abs() < 1e-12, "{}", e.std_error);
        assert!((e.ci_high - e.mean - 12.706_204_736_175 * 0.9).abs() < 1e-9);
        assert_eq!(w.newell_kmh, -18.0);
        assert_eq!(w.sugiyama_kmh, -20.0);
        assert!(
            w.text().starts_with("wave speed -18.9 km/h (95 % CI"),
            "{}",
            w.text()
        );
        let none = wave_summary(&[None, None], 7.5, 1.5);
        assert!(none.estimate.is_none());
        assert!(
            none.text().starts_with("wave speed none, 0 of 2 runs"),
            "{}",
            none.text()
        );
        // Newell's -s_j / tau follows the parameters.
        assert_eq!(wave_summary(&[], 10.0, 2.0).newell_kmh, -18.0);
        assert_eq!(wave_summary(&[], 9.0, 1.5).newell_kmh, -21.6);
    }
}
