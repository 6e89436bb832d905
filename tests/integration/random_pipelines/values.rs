//! Values for the random pipelines: a seeded splitmix64 stream, hostile names, TOML literals,
//! and each param's value by its declared kind and bounds (in range, at and past the bounds,
//! extremes, now and then of the wrong type).

use servoflow::core::{ParamKind, ParamSpec};

/// A small deterministic generator (splitmix64).
pub(super) struct Rng(pub(super) u64);

impl Rng {
    pub(super) fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    pub(super) fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    /// True with probability `p`.
    pub(super) fn chance(&mut self, p: f64) -> bool {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64 <= p
    }
    pub(super) fn pick<'a, T>(&mut self, xs: &'a [T]) -> &'a T {
        &xs[self.below(xs.len())]
    }
    pub(super) fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next() >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// Names a user might write by accident or an adversary on purpose.
const HOSTILE: &[&str] = &[
    "",
    ".",
    "..",
    "a/b",
    "../../x",
    "a\\b",
    "a,b",
    "q\"q",
    "new\nline",
    "tab\tx",
    "bell\u{7}",
    "t",
    "fn",
    "größe Ω",
    "a.b",
    " ",
    "-",
    "💥",
    "in",
    "out",
    "x y",
    "$k",
    "[x]",
    "'",
    "#",
];

/// A TOML basic string holding `s` exactly.
pub(super) fn q(s: &str) -> String {
    let mut o = String::from('"');
    for c in s.chars() {
        match c {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            c if c.is_control() => o.push_str(&format!("\\u{:04X}", c as u32)),
            c => o.push(c),
        }
    }
    o.push('"');
    o
}

/// How adversarial one case is: 0 = plausible input, 1 = some bad values, 2 = anything.
#[derive(Clone, Copy, PartialEq, PartialOrd)]
pub(super) struct Level(pub(super) u8);

pub(super) struct Gen {
    pub(super) rng: Rng,
    pub(super) level: Level,
    /// Names of `[params]` entries that block params may reference.
    pub(super) params: Vec<String>,
}

/// A float literal TOML accepts (never NaN or inf: those have their own catalog cases).
pub(super) fn lit(x: f64) -> String {
    if x.is_finite() {
        format!("{x:?}")
    } else {
        "1e308".into()
    }
}

impl Gen {
    pub(super) fn name(&mut self, i: usize, what: &str) -> String {
        if self.level.0 == 0 || !self.rng.chance(0.1) {
            return format!("{what}{i}");
        }
        match self.rng.below(8) {
            0 => "n".repeat(1 + self.rng.below(2000)),
            _ => self.rng.pick(HOSTILE).to_string(),
        }
    }

    /// A number for `spec`: in range mostly; at level ≥ 1 also boundaries, out-of-range and extremes.
    fn number(&mut self, spec: &ParamSpec) -> f64 {
        let b = &spec.bounds;
        let floor = if spec.kind == ParamKind::UInt {
            0.0
        } else {
            -10.0
        };
        let lo = b.min.or(b.gt).unwrap_or(floor);
        let hi = b.max.or(b.lt).unwrap_or(lo.max(0.0) + 10.0);
        let small_hi = hi.min(lo.max(0.0) + 10.0).max(lo);
        if self.level.0 == 0 || self.rng.chance(0.6) {
            let x = if self.rng.chance(0.8) {
                self.rng.uniform(lo, small_hi)
            } else {
                self.rng.uniform(lo, hi)
            };
            return match spec.kind {
                ParamKind::Int | ParamKind::UInt => x.round(),
                _ => x,
            };
        }
        let extremes = [
            0.0, -0.0, 1.0, -1.0, 1e308, -1e308, 5e-324, 1e-300, 4e9, 9.2e18, 1e19, -4e9,
        ];
        match self.rng.below(4) {
            0 => *self
                .rng
                .pick(&[lo, hi, b.gt.unwrap_or(lo), b.lt.unwrap_or(hi)]),
            1 => hi * 2.0 + 1.0,
            2 => lo - 1.0,
            _ => *self.rng.pick(&extremes),
        }
    }

    fn int_lit(&mut self, spec: &ParamSpec) -> String {
        let x = self.number(spec);
        if self.level.0 >= 1 && self.rng.chance(0.05) {
            return self
                .rng
                .pick(&[
                    "9223372036854775807",
                    "-9223372036854775808",
                    "4000000000",
                    "-1",
                ])
                .to_string();
        }
        if x.abs() < 9.2e18 {
            format!("{}", x as i64)
        } else {
            lit(x)
        }
    }

    fn array(&mut self, spec: &ParamSpec, len: usize) -> String {
        let xs: Vec<String> = (0..len).map(|_| lit(self.number(spec))).collect();
        format!("[{}]", xs.join(", "))
    }

    fn length(&mut self, fixed: Option<usize>) -> usize {
        let n = fixed.unwrap_or_else(|| *self.rng.pick(&[0, 1, 2, 3, 3, 4, 6, 7]));
        if self.level.0 >= 1 && self.rng.chance(0.1) {
            return *self.rng.pick(&[0, n + 1, n.saturating_sub(1), 70_000]);
        }
        n
    }

    /// A value for one param, as TOML text.
    pub(super) fn value(&mut self, spec: &ParamSpec) -> String {
        if !self.params.is_empty() && self.rng.chance(0.08) {
            let p = self.rng.pick(&self.params).clone();
            return q(&format!("${p}"));
        }
        if self.level.0 >= 2 && self.rng.chance(0.05) {
            return self
                .rng
                .pick(&[
                    "\"text\"",
                    "true",
                    "[]",
                    "[[1.0]]",
                    "{ a = 1 }",
                    "\"$nope\"",
                ])
                .to_string();
        }
        match &spec.kind {
            ParamKind::Float => lit(self.number(spec)),
            ParamKind::Int | ParamKind::UInt => self.int_lit(spec),
            ParamKind::Bool => self.rng.pick(&["true", "false"]).to_string(),
            ParamKind::Str => {
                let texts = ["x", "", "sinusoid", "constant", "a/b", "💥"];
                let text = *self.rng.pick(&texts);
                q(text)
            }
            ParamKind::Choice(c) => {
                if self.level.0 >= 1 && self.rng.chance(0.1) {
                    q("bogus")
                } else {
                    let choice = *self.rng.pick(c);
                    q(choice)
                }
            }
            ParamKind::FloatArray(n) => {
                let len = self.length(*n);
                self.array(spec, len)
            }
            ParamKind::FloatOrArray => {
                if self.rng.chance(0.5) {
                    lit(self.number(spec))
                } else {
                    let len = self.length(None);
                    self.array(spec, len)
                }
            }
            ParamKind::FloatMatrix => {
                let rows = self.length(None).min(8);
                let cols = *self.rng.pick(&[1, 2, 3, 3, 7]);
                let r: Vec<String> = (0..rows).map(|_| self.array(spec, cols)).collect();
                format!("[{}]", r.join(", "))
            }
        }
    }
}
