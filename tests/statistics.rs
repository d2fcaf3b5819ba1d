//! Statistical checks of the model and its noise, with fixed seeds and
//! tolerances derived from the sample size (each stated where it is used).

use stopgo_kernel::noise::{Stream, standard_normal, stream_rng};
use stopgo_kernel::{Config, Road, Sigma, Sim};

/// The sanity law of docs/model.md §2: behind a constant-speed leader and
/// away from the speed bounds, follower n's stationary speed std is
/// `sigma * sqrt(2 n)`.
///
/// In the linear regime `v[n](t + tau) = v[n-1](t) + sigma (xi[n](t) -
/// xi[n](t - tau))`, so each follower's speed is a Gaussian MA(1) process
/// with lag-1 autocorrelation -1/2 and none beyond. For such a process the
/// sample variance over T states has variance `2 s^4 / T * (1 + 2 * 0.25)
/// = 3 s^4 / T`, so the sample std has standard error `s * sqrt(3 / T) / 2`.
/// We allow 5 of those per follower (a false alarm over 100 followers has
/// probability below 1e-4, and the seed is fixed anyway).
#[test]
fn speed_std_grows_as_sigma_sqrt_2n() {
    // s0 = 26.25 m puts the equilibrium at 12.5 m/s, 3.5 standard deviations
    // of follower 100 away from both 0 and u0, so clamping is negligible.
    let config = law_config(100);
    assert_sqrt_2n_law::<100>(&config, 0.25, 2024, 25_000, 4);
}

/// The same law for a constant *table*: a flat two-point table takes the
/// per-step interpolation path rather than the fixed noise amplitude.
/// Follower 60's std of 2.7 m/s keeps 4.6 standard deviations from both 0
/// and u0; 5 SE per follower gives a false alarm over 60 followers with
/// probability below 1e-4.
#[test]
fn speed_std_grows_as_sigma_sqrt_2n_for_a_constant_table() {
    let sigma = 0.25;
    let mut config = law_config(60);
    config.params.sigma = Sigma::table(&[(0.0, sigma), (25.0, sigma)]).unwrap();
    assert_eq!(config.params.sigma.constant_value(), None);
    assert_sqrt_2n_law::<60>(&config, sigma, 77, 20_000, 3);
}

/// An all-HV open road of `vehicles` followers at equilibrium 12.5 m/s,
/// with a warm-up long enough to be stationary (after n + 1 steps).
fn law_config(vehicles: usize) -> Config<'static> {
    let mut config = Config::open_road(vehicles);
    config.road = Road::Open {
        initial_spacing: 26.25,
    };
    config.warmup_steps = 2 * vehicles as u64;
    config
}

/// Asserts `sigma * sqrt(2 n)` within 5 standard errors for every follower
/// of `config` (N of them), from `runs` runs of `steps_in_window` states.
fn assert_sqrt_2n_law<const N: usize>(
    config: &Config<'_>,
    sigma: f64,
    seed: u64,
    steps_in_window: u64,
    runs: u64,
) {
    let mut variance_sum = vec![0.0; N];
    for run in 0..runs {
        let mut sim = Sim::<N>::new(config, seed, run).unwrap();
        sim.run(config.warmup_steps + steps_in_window - 1);
        assert_eq!(sim.metrics().window_count(), steps_in_window);
        assert_eq!(sim.metrics().guard_activations(), 0);
        for (n, sum) in variance_sum.iter_mut().enumerate() {
            *sum += sim.metrics().speed_std(n).powi(2);
        }
    }
    let total_states = (runs * steps_in_window) as f64;
    for (slot, sum) in variance_sum.iter().enumerate() {
        let n = (slot + 1) as f64;
        let expected = sigma * (2.0 * n).sqrt();
        let measured = (sum / runs as f64).sqrt();
        let standard_error = expected * (3.0 / total_states).sqrt() / 2.0;
        assert!(
            (measured - expected).abs() < 5.0 * standard_error,
            "follower {n}: std {measured}, law {expected}, 5 SE = {}",
            5.0 * standard_error
        );
    }
}

/// Standard normal CDF through libm's erfc (accurate in both tails).
fn normal_cdf(x: f64) -> f64 {
    0.5 * libm::erfc(-x / std::f64::consts::SQRT_2)
}

/// Moments, tails and a Kolmogorov-Smirnov test of the ziggurat sampler on
/// 2 million draws.
#[test]
fn normal_sampler_is_standard_normal() {
    const DRAWS: usize = 2_000_000;
    let n = DRAWS as f64;
    let mut rng = stream_rng(7, 0, Stream::Noise);
    let mut draws: Vec<f64> = (0..DRAWS).map(|_| standard_normal(&mut rng)).collect();
    let mean = draws.iter().sum::<f64>() / n;
    let central = |k: i32| draws.iter().map(|x| (x - mean).powi(k)).sum::<f64>() / n;
    let (m2, m3, m4) = (central(2), central(3), central(4));
    let skewness = m3 / m2.powf(1.5);
    let excess_kurtosis = m4 / (m2 * m2) - 3.0;
    // Standard errors of the sample moments of a normal sample of size n:
    // mean 1/sqrt(n), variance sqrt(2/n), skewness sqrt(6/n), kurtosis
    // sqrt(24/n). Each is allowed 5 standard errors.
    assert!(mean.abs() < 5.0 / n.sqrt(), "mean {mean}");
    assert!((m2 - 1.0).abs() < 5.0 * (2.0 / n).sqrt(), "variance {m2}");
    assert!(
        skewness.abs() < 5.0 * (6.0 / n).sqrt(),
        "skewness {skewness}"
    );
    assert!(
        excess_kurtosis.abs() < 5.0 * (24.0 / n).sqrt(),
        "kurtosis {excess_kurtosis}"
    );

    // The tail beyond the ziggurat's base, R = 3.654..., has its own code
    // path: its count is binomial(n, q), allowed 5 standard deviations. The
    // count is fixed by the choice of layer 0, not by the tail sampler; the
    // law of the tail draws themselves is tested on 10^5 of them in the
    // kernel (`tail_draws_follow_the_normal_tail`), and the wedges' acceptance
    // layer by layer (`wedge_acceptance_matches_its_exact_probability`).
    let r = stopgo_kernel::noise::ZIG_R;
    let q = 2.0 * (1.0 - normal_cdf(r));
    let beyond = draws.iter().filter(|x| x.abs() > r).count() as f64;
    let sd = (n * q * (1.0 - q)).sqrt();
    assert!(
        (beyond - n * q).abs() < 5.0 * sd,
        "{beyond} beyond R, expected {}",
        n * q
    );
    assert!(draws.iter().any(|&x| x > 4.5) && draws.iter().any(|&x| x < -4.5));

    // Kolmogorov-Smirnov: sqrt(n) D is asymptotically Kolmogorov-distributed;
    // its 0.1 % critical value is 1.949.
    draws.sort_by(f64::total_cmp);
    let mut d: f64 = 0.0;
    for (i, &x) in draws.iter().enumerate() {
        let cdf = normal_cdf(x);
        d = d.max((i + 1) as f64 / n - cdf).max(cdf - i as f64 / n);
    }
    assert!(
        n.sqrt() * d < 1.949,
        "KS statistic sqrt(n) D = {}",
        n.sqrt() * d
    );
}

/// The ring of HVs develops stop-and-go: the spread across vehicles grows
/// until speeds saturate at 0 (docs/model.md §2).
#[test]
fn hv_ring_develops_stop_and_go() {
    let config = Config::ring(2500.0, 100);
    let mut sim = Sim::<100>::new(&config, 5, 0).unwrap();
    let start = sim.speed_spread();
    sim.run(10);
    let early = sim.speed_spread();
    let mut top = 0.0f64;
    for _ in 0..2000 {
        sim.step();
        top = top.max(sim.speeds().iter().copied().fold(0.0, f64::max));
    }
    let late = sim.speed_spread();
    assert!(start < 1e-12, "uniform start, spread {start}");
    assert!(late > 4.0 * early, "spread {early} -> {late}");
    // Saturated between the bounds: vehicles stop, and others reach u0.
    assert!(sim.metrics().stopped_vehicle_steps() > 0);
    assert_eq!(top, config.params.free_flow_speed);
}
