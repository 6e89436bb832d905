//! The streaming reducer: every metric's samples folded tick by tick into running statistics
//! (count, sum, sum of squares, min, max, last, Welford's mean and M2). All buffers are sized when
//! the simulation is built, so a tick allocates nothing.

use super::{MetricSpec, Rate, Reduction};
use crate::signal::Signal;

/// A metric resolved against a built model: its spec, where its sources are, which components
/// it reads and which ticks give samples.
#[derive(Clone, Debug, PartialEq)]
pub struct ResolvedMetric {
    /// The declaration.
    pub spec: MetricSpec,
    /// The signal as (block index, output index); `None` when a preset's key has no source in
    /// this pipeline (the metric is declared, so tables keep its columns, but has no value).
    pub signal: Option<(usize, usize)>,
    /// The reference as (block index, output index), if any.
    pub reference: Option<(usize, usize)>,
    /// The components read (0-based, checked against the signal's length).
    pub components: Vec<usize>,
    /// First tick that gives a sample (from the window's `from`).
    pub k_from: u64,
    /// Last tick that gives a sample (from the window's `to`; `u64::MAX` without one).
    pub k_to: u64,
}

/// Which running statistics a metric's reductions read; the others are not kept (a tick pays only
/// for the figures the run reports).
#[derive(Clone, Copy, Debug, Default)]
struct Needs {
    /// min and max (`min`, `max`).
    extremes: bool,
    /// sum and sum of squares (`mean`, `rms`, `integral`).
    sums: bool,
    /// Welford's mean and M2 (`std`).
    welford: bool,
}

impl Needs {
    fn of(reduce: &[Reduction]) -> Self {
        let any = |f: fn(&Reduction) -> bool| reduce.iter().any(f);
        Needs {
            extremes: any(|r| matches!(r, Reduction::Min | Reduction::Max)),
            sums: any(|r| matches!(r, Reduction::Mean | Reduction::Rms | Reduction::Integral)),
            welford: any(|r| matches!(r, Reduction::Std)),
        }
    }
}

/// Running statistics of one stream of samples (those its [`Needs`] ask for; `n` and `last` always).
#[derive(Clone, Debug, Default)]
struct Stat {
    needs: Needs,
    n: u64,
    sum: f64,
    sumsq: f64,
    max: f64,
    min: f64,
    last: f64,
    w_mean: f64,
    w_m2: f64,
}

impl Stat {
    fn new(needs: Needs) -> Self {
        Stat {
            needs,
            ..Stat::default()
        }
    }

    #[inline]
    fn push(&mut self, x: f64) {
        if self.needs.extremes {
            if self.n == 0 {
                self.max = x;
                self.min = x;
            }
            // NaN-propagating max/min, so a diverged run cannot look good.
            self.max = if x.is_nan() || self.max.is_nan() {
                f64::NAN
            } else {
                self.max.max(x)
            };
            self.min = if x.is_nan() || self.min.is_nan() {
                f64::NAN
            } else {
                self.min.min(x)
            };
        }
        self.n += 1;
        if self.needs.sums {
            self.sum += x;
            self.sumsq += x * x;
        }
        self.last = x;
        if self.needs.welford {
            let delta = x - self.w_mean;
            self.w_mean += delta / self.n as f64;
            self.w_m2 += delta * (x - self.w_mean);
        }
    }

    fn reduce(&self, r: Reduction, dt: f64) -> f64 {
        let n = self.n as f64;
        match r {
            Reduction::Min => self.min,
            Reduction::Max => self.max,
            Reduction::Mean => self.sum / n,
            Reduction::Rms => (self.sumsq / n).sqrt(),
            Reduction::Final => self.last,
            Reduction::Std => (self.w_m2 / n).max(0.0).sqrt(),
            Reduction::Integral => self.sum * dt,
        }
    }
}

/// One metric's accumulator.
#[derive(Clone, Debug)]
struct Acc {
    /// Index into `ResolvedMetric`s.
    metric: usize,
    signal: usize,
    reference: Option<usize>,
    components: Vec<usize>,
    /// The first component when `components` is a run `c0, c0 + 1, …` (read as one slice).
    run_start: Option<usize>,
    rate: Option<Rate>,
    per_component: bool,
    k_from: u64,
    k_to: u64,
    /// This tick's vector (signal − reference, selected components, differenced).
    cur: Vec<f64>,
    /// Last tick's undifferenced vector (for `rate`).
    prev: Vec<f64>,
    has_prev: bool,
    norm: Stat,
    per: Vec<Stat>,
}

impl Acc {
    /// This tick's vector: the selected components of the signal, minus the reference's.
    #[inline]
    fn gather(&mut self, signals: &[Signal]) {
        let s = signals[self.signal].as_vector();
        let r = self.reference.map(|i| signals[i].as_vector());
        let w = self.cur.len();
        match (self.run_start, r) {
            (Some(c0), None) => self.cur.copy_from_slice(&s[c0..c0 + w]),
            (Some(c0), Some(r)) => {
                let (s, r) = (&s[c0..c0 + w], &r[c0..c0 + w]);
                for ((o, x), y) in self.cur.iter_mut().zip(s).zip(r) {
                    *o = x - y;
                }
            }
            (None, _) => {
                for (o, &c) in self.cur.iter_mut().zip(&self.components) {
                    *o = match r {
                        Some(r) => s[c] - r[c],
                        None => s[c],
                    };
                }
            }
        }
    }

    /// Replaces this tick's vector by its difference to last tick's (per tick, or over `dt`).
    #[inline]
    fn difference(&mut self, rate: Rate, dt: f64) {
        for (c, p) in self.cur.iter_mut().zip(self.prev.iter_mut()) {
            let y = *c;
            let d = y - *p;
            *p = y;
            *c = match rate {
                Rate::PerTick => d,
                Rate::PerSecond => d / dt,
            };
        }
        self.has_prev = true;
    }
}

/// Streaming metrics over a run.
#[derive(Clone, Debug, Default)]
pub struct MetricsAcc {
    metrics: Vec<ResolvedMetric>,
    accs: Vec<Acc>,
    dt: f64,
}

/// One metric's values at the end of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct MetricResult {
    /// The declaration.
    pub spec: MetricSpec,
    /// The components read.
    pub components: Vec<usize>,
    /// Samples taken (0 when the metric has no source or its window saw no tick).
    pub count: u64,
    /// One value per reduction of `spec.reduce` (the norm's; empty for a per-component metric or
    /// without samples).
    pub values: Vec<f64>,
    /// Per component (in `components` order), one value per reduction (per-component metrics).
    pub per_component: Vec<Vec<f64>>,
}

impl MetricResult {
    /// Whether the metric has values (a source and at least one sample).
    pub fn has_values(&self) -> bool {
        self.count > 0
    }
    /// The value of reduction `r` (of component index `c` among `components`, for a
    /// per-component metric), if computed.
    pub fn get(&self, r: Reduction, c: Option<usize>) -> Option<f64> {
        if !self.has_values() {
            return None;
        }
        let slot = self.spec.reduce.iter().position(|x| *x == r)?;
        match c {
            None => self.values.get(slot).copied(),
            Some(c) => self.per_component.get(c)?.get(slot).copied(),
        }
    }
}

impl MetricsAcc {
    /// Accumulators for `metrics`; `global(block, port)` is the engine's signal index of an
    /// output port; `dt` the base tick (s).
    pub fn new(
        metrics: &[ResolvedMetric],
        global: impl Fn(usize, usize) -> usize,
        dt: f64,
    ) -> Self {
        let accs =
            metrics
                .iter()
                .enumerate()
                .filter_map(|(i, m)| {
                    let (b, p) = m.signal?;
                    let w = m.components.len();
                    let needs = Needs::of(&m.spec.reduce);
                    Some(Acc {
                        metric: i,
                        signal: global(b, p),
                        reference: m.reference.map(|(b, p)| global(b, p)),
                        components: m.components.clone(),
                        run_start: m.components.first().copied().filter(|&c0| {
                            m.components.iter().enumerate().all(|(j, &c)| c == c0 + j)
                        }),
                        rate: m.spec.rate,
                        per_component: m.spec.per_component,
                        k_from: m.k_from,
                        k_to: m.k_to,
                        cur: vec![0.0; w],
                        prev: vec![0.0; w],
                        has_prev: false,
                        norm: Stat::new(needs),
                        per: vec![Stat::new(needs); if m.spec.per_component { w } else { 0 }],
                    })
                })
                .collect();
        MetricsAcc {
            metrics: metrics.to_vec(),
            accs,
            dt,
        }
    }

    /// Whether no metric has a source (then [`accumulate`](MetricsAcc::accumulate) does nothing).
    pub fn is_empty(&self) -> bool {
        self.accs.is_empty()
    }

    /// Adds tick `k` (after the tick's outputs and updates; `signals` indexed as in `new`).
    pub fn accumulate(&mut self, k: u64, signals: &[Signal]) {
        let dt = self.dt;
        for a in &mut self.accs {
            a.gather(signals);
            if let Some(rate) = a.rate {
                let first = !a.has_prev;
                a.difference(rate, dt);
                if first {
                    continue;
                }
            }
            if k < a.k_from || k > a.k_to {
                continue;
            }
            if a.per_component {
                for (st, &x) in a.per.iter_mut().zip(a.cur.iter()) {
                    st.push(x);
                }
            } else {
                let n = match a.cur[..] {
                    [x] => x.abs(),
                    ref v => {
                        let mut n2 = 0.0;
                        for &x in v {
                            n2 += x * x;
                        }
                        n2.sqrt()
                    }
                };
                a.norm.push(n);
            }
        }
    }

    /// Every declared metric's values so far, in declaration order.
    pub fn results(&self) -> Vec<MetricResult> {
        self.metrics
            .iter()
            .enumerate()
            .map(|(i, m)| {
                let mut res = MetricResult {
                    spec: m.spec.clone(),
                    components: m.components.clone(),
                    count: 0,
                    values: vec![],
                    per_component: vec![],
                };
                if let Some(a) = self.accs.iter().find(|a| a.metric == i) {
                    let red = |st: &Stat| -> Vec<f64> {
                        m.spec
                            .reduce
                            .iter()
                            .map(|&r| st.reduce(r, self.dt))
                            .collect()
                    };
                    if a.per_component {
                        res.count = a.per.first().map(|s| s.n).unwrap_or(0);
                        res.per_component = a.per.iter().map(red).collect();
                    } else {
                        res.count = a.norm.n;
                        res.values = red(&a.norm);
                    }
                }
                res
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn metric(spec: MetricSpec, width: usize, reference: bool) -> ResolvedMetric {
        ResolvedMetric {
            spec,
            signal: Some((0, 0)),
            reference: reference.then_some((0, 1)),
            components: (0..width).collect(),
            k_from: 0,
            k_to: u64::MAX,
        }
    }

    /// Runs the accumulator over `xs` (and `refs`, the reference per tick) with one signal per port.
    fn run(m: ResolvedMetric, xs: &[Vec<f64>], refs: &[Vec<f64>], dt: f64) -> MetricResult {
        let mut acc = MetricsAcc::new(&[m], |_, p| p, dt);
        for (k, x) in xs.iter().enumerate() {
            let r = refs.get(k).cloned().unwrap_or_else(|| vec![0.0; x.len()]);
            acc.accumulate(k as u64, &[Signal::Vector(x.clone()), Signal::Vector(r)]);
        }
        acc.results().remove(0)
    }

    const ALL: [Reduction; 7] = Reduction::ALL;

    #[test]
    fn reductions_of_the_euclidean_norm() {
        // Norms 5, 0, 13 (3-4-5 and 5-12-13 triangles).
        let xs = vec![vec![3.0, 4.0], vec![0.0, 0.0], vec![5.0, 12.0]];
        let r = run(metric(MetricSpec::new("e", &ALL), 2, false), &xs, &[], 0.5);
        assert_eq!(r.count, 3);
        let mean = 6.0;
        let want = [
            0.0,
            13.0,
            mean,
            ((25.0 + 169.0) / 3.0f64).sqrt(),
            13.0,
            (((5.0 - mean) * (5.0 - mean) + mean * mean + 49.0) / 3.0f64).sqrt(),
            18.0 * 0.5,
        ];
        for (i, w) in want.iter().enumerate() {
            assert!(
                (r.values[i] - w).abs() < 1e-12,
                "{:?}: {} vs {w}",
                ALL[i],
                r.values[i]
            );
        }
    }

    #[test]
    fn reference_is_subtracted_before_the_norm() {
        let xs = vec![vec![1.0, 1.0, 1.0]];
        let refs = vec![vec![1.0, -1.0, 3.0]];
        let r = run(
            metric(MetricSpec::new("d", &[Reduction::Max]), 3, true),
            &xs,
            &refs,
            1.0,
        );
        assert_eq!(r.values, vec![(0.0f64 + 4.0 + 4.0).sqrt()]);
    }

    #[test]
    fn per_component_keeps_the_sign() {
        let xs = vec![vec![-2.0, 1.0], vec![-4.0, 3.0]];
        let mut spec = MetricSpec::new("z", &[Reduction::Min, Reduction::Mean]);
        spec.per_component = true;
        let r = run(metric(spec, 2, false), &xs, &[], 1.0);
        assert_eq!(r.per_component, vec![vec![-4.0, -3.0], vec![1.0, 2.0]]);
        assert_eq!(r.get(Reduction::Mean, Some(0)), Some(-3.0));
        assert!(r.values.is_empty());
    }

    #[test]
    fn rate_per_second_is_the_rms_of_the_difference_over_dt_for_k_at_least_1() {
        // ν = 0, 1, 3 (one component) with dt = 0.5: rates 2, 4 → RMS √10, one sample fewer.
        let xs = vec![vec![0.0], vec![1.0], vec![3.0]];
        let mut spec = MetricSpec::new("roughness", &[Reduction::Rms, Reduction::Final]);
        spec.rate = Some(Rate::PerSecond);
        let r = run(metric(spec.clone(), 1, false), &xs, &[], 0.5);
        assert_eq!(r.count, 2);
        assert!((r.values[0] - 10.0f64.sqrt()).abs() < 1e-12);
        assert_eq!(r.values[1], 4.0);
        spec.rate = Some(Rate::PerTick);
        let r = run(metric(spec, 1, false), &xs, &[], 0.5);
        assert!((r.values[0] - 2.5f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn components_select_a_slice_before_the_norm() {
        let xs = vec![vec![3.0, 4.0, 100.0, 7.0]];
        let mut m = metric(MetricSpec::new("v", &[Reduction::Max]), 4, false);
        m.components = vec![0, 1];
        assert_eq!(run(m.clone(), &xs, &[], 1.0).values, vec![5.0]);
        m.components = vec![3];
        assert_eq!(run(m, &xs, &[], 1.0).values, vec![7.0]);
    }

    #[test]
    fn window_keeps_only_its_ticks_but_rate_sees_the_tick_before() {
        let xs: Vec<Vec<f64>> = (0..6).map(|k| vec![(k * k) as f64]).collect();
        let mut m = metric(
            MetricSpec::new("w", &[Reduction::Min, Reduction::Max]),
            1,
            false,
        );
        m.k_from = 2;
        m.k_to = 4;
        assert_eq!(run(m.clone(), &xs, &[], 1.0).values, vec![4.0, 16.0]);
        m.spec.rate = Some(Rate::PerTick);
        // Differences at k = 2, 3, 4: 3, 5, 7.
        assert_eq!(run(m, &xs, &[], 1.0).values, vec![3.0, 7.0]);
    }

    #[test]
    fn nan_makes_max_nan_and_a_metric_without_source_has_no_values() {
        let xs = vec![vec![1.0], vec![f64::NAN], vec![2.0]];
        let r = run(
            metric(MetricSpec::new("n", &[Reduction::Max]), 1, false),
            &xs,
            &[],
            1.0,
        );
        assert!(r.values[0].is_nan());
        let mut m = metric(MetricSpec::new("absent", &[Reduction::Max]), 1, false);
        m.signal = None;
        let r = run(m, &xs, &[], 1.0);
        assert!(!r.has_values());
        assert_eq!(r.get(Reduction::Max, None), None);
    }

    #[test]
    fn std_is_stable_for_a_large_offset() {
        let xs: Vec<Vec<f64>> = (0..1000)
            .map(|k| vec![1e9 + if k % 2 == 0 { 1.0 } else { -1.0 }])
            .collect();
        let r = run(
            metric(MetricSpec::new("s", &[Reduction::Std]), 1, false),
            &xs,
            &[],
            1.0,
        );
        assert!((r.values[0] - 1.0).abs() < 1e-6, "{}", r.values[0]);
    }
}
