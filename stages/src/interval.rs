//! 95 % confidence intervals for the rates and means the report and the figures show: the
//! Wilson score interval for a proportion (seeds passing, rollouts reaching the goal,
//! recognition errors) and Student's t interval for a mean over independent repetitions
//! (Fig. 9 trials, experimentation runs).
//!
//! Wilson rather than the normal approximation because many of the rates are at or near 0
//! or 1 (20/20 seeds, 0/10 runs), where the normal interval collapses to a point. The t
//! quantile comes from the Cornish–Fisher expansion of the t distribution around the normal
//! one (four terms; within 5·10⁻⁴ of the tabulated value from 8 degrees of freedom up), with
//! the tabulated values below that.

use figures::format_fixed;

/// The standard normal's 0.975 quantile.
pub const Z95: f64 = 1.959_963_984_540_054;

/// A closed interval `[lo, hi]` around an estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    pub estimate: f64,
    pub lo: f64,
    pub hi: f64,
}

impl Interval {
    /// Whether `x` lies in the interval (ends included, with a rounding tolerance).
    pub fn contains(&self, x: f64) -> bool {
        x >= self.lo - 1e-12 && x <= self.hi + 1e-12
    }

    /// The larger of the distances from the estimate to either end (the half-width of a
    /// symmetric interval), for charts that draw symmetric bands.
    pub fn half_width(&self) -> f64 {
        (self.hi - self.estimate).max(self.estimate - self.lo)
    }

    /// "[lo, hi]" of the interval scaled by `scale` (100 for percent), `digits` decimals.
    pub fn brackets(&self, scale: f64, digits: usize) -> String {
        format!(
            "[{}, {}]",
            format_fixed(scale * self.lo, digits),
            format_fixed(scale * self.hi, digits)
        )
    }
}

/// The Wilson score interval (95 %) of `successes` out of `n`; `None` when `n` is 0.
pub fn wilson(successes: usize, n: usize) -> Option<Interval> {
    if n == 0 {
        return None;
    }
    let (k, n) = (successes.min(n) as f64, n as f64);
    let p = k / n;
    let z2 = Z95 * Z95;
    let denom = n + z2;
    let centre = (k + z2 / 2.0) / denom;
    let half = Z95 / denom * libm::sqrt(k * (n - k) / n + z2 / 4.0);
    Some(Interval {
        estimate: p,
        lo: (centre - half).max(0.0),
        hi: (centre + half).min(1.0),
    })
}

/// Student's t interval (95 %) of a mean from its sample standard deviation `sd` over `n`
/// independent values; `None` below two values (no spread to estimate).
pub fn t_interval(mean: f64, sd: f64, n: usize) -> Option<Interval> {
    if n < 2 {
        return None;
    }
    let half = t975(n - 1) * sd / libm::sqrt(n as f64);
    Some(Interval {
        estimate: mean,
        lo: mean - half,
        hi: mean + half,
    })
}

/// Mean, sample standard deviation (n − 1) and count of `values`, summed in order.
pub fn mean_sd(values: &[f64]) -> (f64, f64, usize) {
    let n = values.len();
    if n == 0 {
        return (f64::NAN, 0.0, 0);
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    let var = if n > 1 {
        values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1) as f64
    } else {
        0.0
    };
    (mean, libm::sqrt(var), n)
}

/// The t interval of the mean of `values` (in order).
pub fn t_interval_of(values: &[f64]) -> Option<Interval> {
    let (mean, sd, n) = mean_sd(values);
    t_interval(mean, sd, n)
}

/// The 0.975 quantile of Student's t with `df` degrees of freedom (`df` ≥ 1).
pub fn t975(df: usize) -> f64 {
    const SMALL: [f64; 7] = [
        12.706_204_736,
        4.302_652_730,
        3.182_446_305,
        2.776_445_105,
        2.570_581_836,
        2.446_911_851,
        2.364_624_252,
    ];
    if df == 0 {
        return f64::INFINITY;
    }
    if df <= SMALL.len() {
        return SMALL[df - 1];
    }
    let (z, n) = (Z95, df as f64);
    let z3 = z * z * z;
    let z5 = z3 * z * z;
    let z7 = z5 * z * z;
    z + (z3 + z) / (4.0 * n)
        + (5.0 * z5 + 16.0 * z3 + 3.0 * z) / (96.0 * n * n)
        + (3.0 * z7 + 19.0 * z5 + 17.0 * z3 - 15.0 * z) / (384.0 * n * n * n)
}

/// "k/n [lo–hi %]": a count with its Wilson interval in percent, no decimals.
pub fn count_with_interval(successes: usize, n: usize) -> String {
    match wilson(successes, n) {
        Some(i) => format!(
            "{successes}/{n} (95 % CI {}–{} %)",
            format_fixed(100.0 * i.lo, 0),
            format_fixed(100.0 * i.hi, 0)
        ),
        None => format!("{successes}/{n}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_hand_computed_values() {
        // 10/11: centre 11.92/14.84, half 1.96/14.84 · sqrt(10/11 + 0.96).
        let i = wilson(10, 11).unwrap();
        assert!(
            (i.lo - 0.6226).abs() < 1e-3 && (i.hi - 0.9838).abs() < 1e-3,
            "{i:?}"
        );
        // 20/20 does not collapse to a point; 0/n starts at 0.
        let all = wilson(20, 20).unwrap();
        assert!((all.lo - 0.8389).abs() < 1e-3 && all.hi == 1.0, "{all:?}");
        assert_eq!(wilson(0, 10).unwrap().lo, 0.0);
        assert!(wilson(0, 0).is_none());
    }

    #[test]
    fn t_quantiles_match_the_tables() {
        // Tabulated 0.975 quantiles of Student's t.
        for (df, t) in [
            (1, 12.706),
            (5, 2.571),
            (8, 2.306),
            (9, 2.262),
            (19, 2.093),
            (49, 2.010),
            (99, 1.984),
        ] {
            assert!(
                (t975(df) - t).abs() < 1.5e-3,
                "df {df}: {} vs {t}",
                t975(df)
            );
        }
    }

    #[test]
    fn t_interval_of_known_sample() {
        // 1..=5: mean 3, sd sqrt(2.5), half-width 2.776 · 1.5811 / 2.2361 = 1.9632.
        let i = t_interval_of(&[1.0, 2.0, 3.0, 4.0, 5.0]).unwrap();
        assert!(
            (i.lo - 1.0368).abs() < 1e-3 && (i.hi - 4.9632).abs() < 1e-3,
            "{i:?}"
        );
        assert!(t_interval_of(&[1.0]).is_none());
    }
}
