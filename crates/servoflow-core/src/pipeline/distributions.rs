//! `[distributions]`: params made random, sampled per run seed (Monte Carlo), from the pipeline
//! file and from a `--distributions FILE` whose entries replace the file's own.

use crate::diag::{hint, Diagnostics, Source};
use crate::doc::{self, Key, Node, Value};

use super::schema;
use super::syntax::Ctx;

/// Parses a `--distributions` file and checks that it holds only a `[distributions]` table.
pub(super) fn parse_extra(e: &Source) -> Result<Node, Diagnostics> {
    let r = doc::parse(e)?;
    let mut ecx = Ctx::new(e);
    r.visit_floats(&mut |x, span| {
        if !x.is_finite() {
            ecx.err(
                span,
                format!("the number {x} is not finite: every number in a distributions file must be finite"),
            );
        }
    });
    match r.as_table() {
        Some(t) if t.iter().any(|(k, _)| k.name == "distributions") => {
            for (k, _) in t {
                if k.name != "distributions" {
                    ecx.err(
                        &k.span,
                        format!(
                            "unknown section `{}` in a distributions file: it holds only [distributions]",
                            k.name
                        ),
                    );
                }
            }
        }
        _ => ecx.err(
            &(0..0),
            "a distributions file needs a [distributions] table (see docs/experiments.md)",
        ),
    }
    if !ecx.errors.is_empty() {
        return Err(Diagnostics(ecx.errors));
    }
    Ok(r)
}

/// Samples the file's `[distributions]` (except the entries `extra` replaces), then `extra`'s,
/// into `params`. Errors in `extra` are reported at its own positions.
pub(super) fn apply_all(
    cx: &mut Ctx,
    root: &Node,
    extra: Option<(&Source, &Node)>,
    params: &mut [(Key, Node)],
    seed: u64,
) {
    let extra_entries: Vec<(Key, Node)> = extra
        .and_then(|(_, r)| r.get("distributions"))
        .and_then(Node::as_table)
        .cloned()
        .unwrap_or_default();
    if let Some(d) = root.get("distributions") {
        match d.as_table() {
            Some(t) => {
                for (k, spec) in t {
                    if extra_entries.iter().any(|(ek, _)| ek.name == k.name) {
                        continue;
                    }
                    apply_distribution(cx, params, k, spec, seed);
                }
            }
            None => cx.err(
                &d.span,
                "[distributions] must be a table: NAME = { uniform = [lo, hi] } etc.",
            ),
        }
    }
    if let Some((esrc, eroot)) = extra {
        let mut ecx = Ctx::new(esrc);
        match eroot.get("distributions") {
            Some(d) if d.as_table().is_some() => {
                for (k, spec) in &extra_entries {
                    apply_distribution(&mut ecx, params, k, spec, seed);
                }
            }
            Some(d) => ecx.err(&d.span, "[distributions] must be a table"),
            None => {}
        }
        cx.errors.extend(ecx.errors);
    }
}

/// A uniform draw in [0, 1) from 53 random bits (portable and exact).
fn unit(rng: &mut rand_chacha::ChaCha8Rng) -> f64 {
    use rand_chacha::rand_core::Rng as _;
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A standard normal draw (Box–Muller, one pair of uniforms per draw).
fn gauss(rng: &mut rand_chacha::ChaCha8Rng) -> f64 {
    let u1 = 1.0 - unit(rng); // (0, 1]
    let u2 = unit(rng);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// A number or an array of numbers, as a flat vector (`None` if it is neither).
fn numbers(n: &Node) -> Option<(Vec<f64>, bool)> {
    match &n.value {
        Value::Int(_) | Value::Float(_) => Some((vec![n.as_f64()?], false)),
        Value::Array(a) => a
            .iter()
            .map(Node::as_f64)
            .collect::<Option<Vec<f64>>>()
            .map(|v| (v, true)),
        _ => None,
    }
}

/// Validates one `[distributions]` entry and replaces the param by its sample.
fn apply_distribution(cx: &mut Ctx, params: &mut [(Key, Node)], k: &Key, spec: &Node, seed: u64) {
    let names: Vec<String> = params.iter().map(|(pk, _)| pk.name.clone()).collect();
    let Some(slot) = params.iter_mut().find(|(pk, _)| pk.name == k.name) else {
        cx.err(
            &k.span,
            format!(
                "[distributions] names `{}`, which [params] does not have{}",
                k.name,
                hint(&k.name, names.iter().map(String::as_str))
            ),
        );
        return;
    };
    let entries = match spec.as_table() {
        Some(t) if t.len() == 1 => t,
        _ => {
            cx.err(
                &spec.span,
                format!(
                    "distribution of `{}` must be one inline table such as {{ uniform = [lo, hi] }}, {{ normal = [mean, sd] }}, {{ scale_uniform = [0.7, 1.3] }}, {{ scale_normal = [1, 0.1] }} or {{ choice = [a, b] }}",
                    k.name
                ),
            );
            return;
        }
    };
    let (kind, args) = (&entries[0].0, &entries[0].1);
    if !schema::DISTRIBUTIONS.check_key(cx, &kind.name, &kind.span) {
        return;
    }
    let mut rng = {
        use rand_chacha::rand_core::SeedableRng as _;
        rand_chacha::ChaCha8Rng::seed_from_u64(crate::seed::mix_seed(
            seed,
            &format!("distributions.{}", k.name),
        ))
    };
    let Some(list) = args.as_array() else {
        cx.err(&args.span, format!("`{}` takes an array", kind.name));
        return;
    };
    if kind.name == "choice" {
        if list.is_empty() {
            cx.err(&args.span, "choice needs at least one value");
            return;
        }
        let i = ((unit(&mut rng) * list.len() as f64) as usize).min(list.len() - 1);
        let mut v = list[i].clone();
        v.span = args.span.clone();
        slot.1 = v;
        return;
    }
    if let Some(v) = sample_numeric(cx, &slot.1, k, kind, args, &mut rng) {
        slot.1 = v;
    }
}

/// The two arguments of a numeric distribution, each expanded to the param's `n` elements.
fn numeric_args(
    cx: &mut Ctx,
    list: &[Node],
    k: &Key,
    n: usize,
    base_is_array: bool,
) -> Option<(Vec<f64>, Vec<f64>)> {
    let mut arg = |node: &Node| -> Option<Vec<f64>> {
        match numbers(node) {
            Some((v, false)) => Some(vec![v[0]; n]),
            Some((v, true)) if v.len() == n && base_is_array => Some(v),
            Some((v, true)) => {
                cx.err(
                    &node.span,
                    format!(
                        "this array has {} elements but `{}` {}",
                        v.len(),
                        k.name,
                        if base_is_array {
                            format!("has {n}")
                        } else {
                            "is a number".to_string()
                        }
                    ),
                );
                None
            }
            None => {
                cx.err(
                    &node.span,
                    format!(
                        "expected a number or an array of numbers, found {}",
                        node.a_type_name()
                    ),
                );
                None
            }
        }
    };
    let a = arg(&list[0]);
    let b = arg(&list[1]);
    Some((a?, b?))
}

/// The two arguments of a numeric distribution and the numbers of the param `base` it draws
/// for (and whether `base` is an array); `None` after reporting a wrong arity or a `base` that
/// is not a float or an array of numbers.
fn numeric_base<'a>(
    cx: &mut Ctx,
    base: &Node,
    k: &Key,
    kind: &Key,
    args: &'a Node,
) -> Option<(&'a [Node], Vec<f64>, bool)> {
    let list = args.as_array()?;
    if list.len() != 2 {
        cx.err(
            &args.span,
            format!(
                "`{}` takes two entries, [{}], found {}",
                kind.name,
                if kind.name.contains("uniform") {
                    "lo, hi"
                } else {
                    "mean, sd"
                },
                list.len()
            ),
        );
        return None;
    }
    let Some((base_vals, base_is_array)) = numbers(base) else {
        cx.err(
            &k.span,
            format!(
                "`{}` is {} in [params]: only numbers and arrays of numbers can have a numeric distribution (use choice)",
                k.name,
                base.a_type_name()
            ),
        );
        return None;
    };
    if matches!(base.value, Value::Int(_)) {
        cx.err(&k.span, format!("`{}` is an integer in [params]: a numeric distribution gives floats; use {{ choice = [...] }}", k.name));
        return None;
    }
    Some((list, base_vals, base_is_array))
}

/// Checks a numeric distribution's arguments against the param `base` and draws its sample
/// (`None` after reporting an error).
fn sample_numeric(
    cx: &mut Ctx,
    base: &Node,
    k: &Key,
    kind: &Key,
    args: &Node,
    rng: &mut rand_chacha::ChaCha8Rng,
) -> Option<Node> {
    let (list, base_vals, base_is_array) = numeric_base(cx, base, k, kind, args)?;
    let n = base_vals.len();
    let (a, b) = numeric_args(cx, list, k, n, base_is_array)?;
    let uniform = kind.name.ends_with("uniform");
    for (x, y) in a.iter().zip(&b) {
        if uniform && x > y {
            cx.err(
                &args.span,
                format!(
                    "{}: lower bound {x} is above the upper bound {y}",
                    kind.name
                ),
            );
            return None;
        }
        if !uniform && *y < 0.0 {
            cx.err(
                &args.span,
                format!("{}: standard deviation {y} is negative", kind.name),
            );
            return None;
        }
    }
    let scale = kind.name.starts_with("scale_");
    let out: Vec<f64> = (0..n)
        .map(|i| {
            let r = if uniform {
                a[i] + (b[i] - a[i]) * unit(rng)
            } else {
                a[i] + b[i] * gauss(rng)
            };
            if scale {
                base_vals[i] * r
            } else {
                r
            }
        })
        .collect();
    let span = args.span.clone();
    if let Some(x) = out.iter().find(|x| !x.is_finite()) {
        cx.err(
            &span,
            format!(
                "`{}` drew {x} for `{}`: narrow the distribution",
                kind.name, k.name
            ),
        );
        return None;
    }
    let value = if base_is_array {
        Value::Array(
            out.into_iter()
                .map(|x| Node {
                    span: span.clone(),
                    value: Value::Float(x),
                })
                .collect(),
        )
    } else {
        Value::Float(out[0])
    };
    Some(Node { span, value })
}
