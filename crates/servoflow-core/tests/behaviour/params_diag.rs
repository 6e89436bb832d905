//! Parameter schemas (`params.rs`: kinds, bounds, defaults, TOML round trips) and diagnostics
//! (`diag.rs`: positions, formatting, did-you-mean), each rule at its boundary.

use servoflow_core::diag::{did_you_mean, hint, Diagnostic, Diagnostics, Source};
use servoflow_core::doc::Node;
use servoflow_core::params::{
    float_or_array, Bounds, FloatOrArray, ParamKind, ParamSpec, ParamType, ParamValues, Params,
};

fn node(toml_value: &str) -> Node {
    let t: toml::Table = format!("v = {toml_value}").parse().unwrap();
    Node::from_toml(&t["v"])
}

fn check(kind: &ParamKind, v: &str) -> Result<(), String> {
    kind.check(&node(v))
}

#[test]
fn kinds_describe_themselves() {
    let d: Vec<String> = [
        ParamKind::Float,
        ParamKind::Int,
        ParamKind::UInt,
        ParamKind::Bool,
        ParamKind::Str,
        ParamKind::Choice(vec!["a", "b"]),
        ParamKind::FloatArray(Some(3)),
        ParamKind::FloatArray(None),
        ParamKind::FloatOrArray,
        ParamKind::FloatMatrix,
    ]
    .iter()
    .map(|k| k.describe())
    .collect();
    assert_eq!(
        d,
        [
            "float",
            "integer",
            "unsigned integer",
            "bool",
            "string",
            "one of \"a\" | \"b\"",
            "array of 3 floats",
            "array of floats",
            "float or array of floats",
            "array of arrays of floats"
        ]
    );
}

#[test]
fn kinds_accept_their_values_and_say_what_was_found_otherwise() {
    use ParamKind::*;
    for (k, ok, bad) in [
        (Float, vec!["1.5", "2"], vec!["\"x\"", "true", "[1.0]"]),
        (Int, vec!["-3"], vec!["1.5", "\"3\""]),
        (UInt, vec!["0", "7"], vec!["1.5"]),
        (Bool, vec!["false"], vec!["0"]),
        (Str, vec!["\"s\""], vec!["1"]),
        (FloatArray(None), vec!["[]", "[1, 2.5]"], vec!["1.0"]),
        (
            FloatOrArray,
            vec!["1", "2.5", "[1, 2]"],
            vec!["\"x\"", "true"],
        ),
        (
            FloatMatrix,
            vec!["[]", "[[1, 2], [3.5]]"],
            vec!["[1, 2]", "[[1], [\"x\"]]", "1"],
        ),
    ] {
        for v in ok {
            assert_eq!(check(&k, v), Ok(()), "{k:?} {v}");
        }
        for v in bad {
            let e = check(&k, v).unwrap_err();
            assert!(
                e.starts_with(&format!("expected {}, found ", k.describe())),
                "{k:?} {v}: {e}"
            );
        }
    }
    assert_eq!(
        check(&Float, "\"x\""),
        Err("expected float, found a string".into())
    );
    assert_eq!(check(&UInt, "-1"), Err("must be ≥ 0, got -1".into()));
    let c = Choice(vec!["euler", "zoh"]);
    assert_eq!(check(&c, "\"zoh\""), Ok(()));
    assert_eq!(
        check(&c, "\"eulr\""),
        Err("\"eulr\" is not allowed (did you mean `euler`?)".into())
    );
    assert!(check(&c, "1").unwrap_err().starts_with("expected one of"));
    assert_eq!(
        check(&FloatArray(None), "[1, \"x\"]"),
        Err("array elements must be numbers, found a string".into())
    );
    assert_eq!(check(&FloatArray(Some(3)), "[1, 2, 3]"), Ok(()));
    assert_eq!(
        check(&FloatArray(Some(3)), "[1, 2]"),
        Err("must have exactly 3 elements, got 2".into())
    );
    assert_eq!(
        check(&FloatOrArray, "[]"),
        Err("must not be an empty array".into())
    );
    assert_eq!(
        check(&FloatOrArray, "[1, true]"),
        Err("array elements must be numbers, found a boolean".into())
    );
}

#[test]
fn bounds_are_checked_at_their_edges_and_reject_nan() {
    let b = Bounds {
        gt: Some(0.0),
        min: Some(1.0),
        lt: Some(5.0),
        max: Some(4.0),
        max_len: Some(3),
    };
    assert_eq!(b.describe(), "> 0, ≥ 1, < 5, ≤ 4, at most 3 elements");
    assert!(!b.is_empty() && Bounds::default().is_empty());
    assert!(!Bounds {
        max_len: Some(1),
        ..Default::default()
    }
    .is_empty());
    assert_eq!(Bounds::default().describe(), "");
    for (bounds, ok, bad, msg) in [
        (
            Bounds {
                gt: Some(0.0),
                ..Default::default()
            },
            1e-300,
            0.0,
            "must be > 0, got 0",
        ),
        (
            Bounds {
                min: Some(1.0),
                ..Default::default()
            },
            1.0,
            0.5,
            "must be ≥ 1, got 0.5",
        ),
        (
            Bounds {
                lt: Some(5.0),
                ..Default::default()
            },
            4.5,
            5.0,
            "must be < 5, got 5",
        ),
        (
            Bounds {
                max: Some(4.0),
                ..Default::default()
            },
            4.0,
            4.5,
            "must be ≤ 4, got 4.5",
        ),
    ] {
        assert_eq!(bounds.check_number(ok), Ok(()), "{bounds:?}");
        assert_eq!(bounds.check_number(bad), Err(msg.to_string()));
        assert!(bounds.check_number(f64::NAN).is_err(), "{bounds:?} NaN");
    }
    // Arrays: the length, then each element with its index; integers are numbers too.
    let spec = ParamSpec::declare("v", &vec![0.0], "m", "values")
        .min(0.0)
        .max_len(3);
    assert_eq!(spec.check(&node("[0, 1, 2]")), Ok(()));
    assert_eq!(
        spec.check(&node("[0, 1, 2, 3]")),
        Err("has 4 elements; at most 3 are allowed (a fixed limit that bounds memory)".into())
    );
    assert_eq!(
        spec.check(&node("[0, -1]")),
        Err("element 1 must be ≥ 0, got -1".into())
    );
    assert_eq!(
        spec.check(&node("[0.5, -1.5]")),
        Err("element 1 must be ≥ 0, got -1.5".into())
    );
    assert_eq!(
        spec.check(&node("[\"x\"]")),
        Err("array elements must be numbers, found a string".into())
    );
    let f = ParamSpec::float("k", 1.0, "s", "gain")
        .gt(0.0)
        .lt(2.0)
        .max(1.5);
    assert_eq!(f.check(&node("-1")), Err("must be > 0, got -1".into()));
    assert_eq!(
        f.check(&node("1.75")),
        Err("must be ≤ 1.5, got 1.75".into())
    );
    assert_eq!(f.check(&node("2")), Err("must be < 2, got 2".into()));
    assert_eq!(f.check(&node("1")), Ok(()));
    assert_eq!((f.name, f.unit, f.doc), ("k", "s", "gain"));
    assert_eq!(f.default, Some(toml::Value::Float(1.0)));
    assert_eq!(
        f.bounds,
        Bounds {
            gt: Some(0.0),
            lt: Some(2.0),
            max: Some(1.5),
            ..Default::default()
        }
    );
    // The length limit is on the rows of a matrix, not on each row.
    let m = ParamSpec::declare("m", &vec![vec![0.0]], "", "rows").max_len(2);
    assert_eq!(m.check(&node("[[1, 2, 3]]")), Ok(()));
    assert!(m.check(&node("[[1], [2], [3]]")).is_err());
}

servoflow_core::params! {
    /// Every parameter type, for the round trips.
    pub struct AllTypes {
        /// a float
        f: f64 = 1.5, unit = "s", min = 0.0;
        /// an integer
        i: i64 = -2;
        /// an unsigned integer
        u: usize = 3;
        /// a flag
        b: bool = true;
        /// a text
        s: String = "x".to_string();
        /// an array
        v: Vec<f64> = vec![1.0, 2.0];
        /// a fixed array
        a: [f64; 2] = [3.0, 4.0];
        /// a matrix
        m: Vec<Vec<f64>> = vec![vec![1.0], vec![2.0, 3.0]];
        /// optional
        o: Option<f64> = None;
        /// a number or an array
        n: FloatOrArray = FloatOrArray(vec![5.0]);
    }
}

#[test]
fn schemas_carry_defaults_units_and_kinds() {
    let s = AllTypes::schema();
    let names: Vec<&str> = s.iter().map(|p| p.name).collect();
    assert_eq!(names, ["f", "i", "u", "b", "s", "v", "a", "m", "o", "n"]);
    let kinds: Vec<String> = s.iter().map(|p| p.kind.describe()).collect();
    assert_eq!(
        kinds,
        [
            "float",
            "integer",
            "unsigned integer",
            "bool",
            "string",
            "array of floats",
            "array of 2 floats",
            "array of arrays of floats",
            "float",
            "float or array of floats"
        ]
    );
    assert_eq!((s[0].unit, s[1].unit, s[0].doc), ("s", "-", "a float"));
    assert_eq!(s[0].bounds.min, Some(0.0));
    let d: Vec<Option<String>> = s
        .iter()
        .map(|p| p.default.as_ref().map(|v| v.to_string()))
        .collect();
    assert_eq!(
        d,
        [
            Some("1.5".into()),
            Some("-2".into()),
            Some("3".into()),
            Some("true".into()),
            Some("\"x\"".into()),
            Some("[1.0, 2.0]".into()),
            Some("[3.0, 4.0]".into()),
            Some("[[1.0], [2.0, 3.0]]".into()),
            None,
            Some("5.0".into()),
        ]
    );
    assert_eq!(
        FloatOrArray(vec![1.0, 2.0]).to_toml().unwrap().to_string(),
        "[1.0, 2.0]"
    );
}

#[test]
fn values_fill_defaults_normalise_numbers_and_read_back() {
    let schema = AllTypes::schema();
    let d = AllTypes::from_values(&ParamValues::defaults(&schema)).unwrap();
    assert_eq!((d.f, d.i, d.u, d.b, d.s.as_str()), (1.5, -2, 3, true, "x"));
    assert_eq!(
        (d.v, d.a, d.m, d.o, d.n),
        (
            vec![1.0, 2.0],
            [3.0, 4.0],
            vec![vec![1.0], vec![2.0, 3.0]],
            None,
            FloatOrArray(vec![5.0])
        )
    );
    let given: Vec<(String, toml::Value)> = "f = 2\ni = 7\nu = 0\nb = false\ns = \"y\"\nv = [1, 2, 3]\na = [5, 6]\nm = [[1, 2]]\no = 4\nn = [1, 2]"
        .parse::<toml::Table>()
        .unwrap()
        .into_iter()
        .collect();
    let vals = ParamValues::from_checked(&schema, &given);
    // Integers become floats where floats are expected, and stay integers elsewhere.
    assert_eq!(vals.get("f"), Some(&toml::Value::Float(2.0)));
    assert_eq!(vals.get("i"), Some(&toml::Value::Integer(7)));
    assert_eq!(vals.get("v").unwrap().to_string(), "[1.0, 2.0, 3.0]");
    assert_eq!(vals.get("m").unwrap().to_string(), "[[1.0, 2.0]]");
    assert_eq!(vals.table().len(), 10);
    let p = AllTypes::from_values(&vals).unwrap();
    assert_eq!(
        (p.f, p.i, p.u, p.b, p.s.as_str(), p.o),
        (2.0, 7, 0, false, "y", Some(4.0))
    );
    assert_eq!(
        (p.v, p.a, p.m, p.n),
        (
            vec![1.0, 2.0, 3.0],
            [5.0, 6.0],
            vec![vec![1.0, 2.0]],
            FloatOrArray(vec![1.0, 2.0])
        )
    );
    assert_eq!(vals.field::<f64>("f"), Ok(2.0));
    assert_eq!(ParamValues::defaults(&schema).get("o"), None);
    assert_eq!(
        vals.field::<f64>("zz"),
        Err("parameter `zz` is missing".into())
    );
    assert_eq!(vals.field::<Option<f64>>("zz"), Ok(None));
    assert_eq!(
        vals.field::<bool>("f"),
        Err("parameter `f`: expected true or false, found float".into())
    );
    assert_eq!(
        vals.field::<String>("f"),
        Err("parameter `f`: expected a string, found float".into())
    );
    assert_eq!(
        vals.field::<i64>("f"),
        Err("parameter `f`: expected an integer, found float".into())
    );
    assert_eq!(
        vals.field::<f64>("s"),
        Err("parameter `s`: expected a number, found string".into())
    );
    assert_eq!(
        vals.field::<Vec<f64>>("f"),
        Err("parameter `f`: expected an array of numbers, found float".into())
    );
    assert_eq!(
        vals.field::<Vec<Vec<f64>>>("f"),
        Err("parameter `f`: expected an array of arrays of numbers, found float".into())
    );
    assert_eq!(
        vals.field::<[f64; 3]>("a"),
        Err("parameter `a`: must have exactly 3 elements, got 2".into())
    );
    assert_eq!(vals.field::<usize>("i").map(|_| ()), Ok(()));
    assert_eq!(
        vals.field::<u32>("f"),
        Err("parameter `f`: expected a non-negative integer, found float".into())
    );
    let neg: Vec<(String, toml::Value)> = vec![("u".into(), toml::Value::Integer(-1))];
    let e = ParamValues::from_checked(&schema, &neg)
        .field::<usize>("u")
        .unwrap_err();
    assert_eq!(e, "parameter `u`: -1 does not fit a usize");
    #[derive(serde::Deserialize)]
    struct Two {
        f: f64,
        s: String,
    }
    let t: Two = ParamValues::from_checked(&schema[..5], &given)
        .parse()
        .unwrap();
    assert_eq!((t.f, t.s.as_str()), (2.0, "y"));
    assert!(ParamValues::defaults(&schema[..1]).parse::<Two>().is_err());
}

#[test]
fn float_or_array_flattens_numbers() {
    let v = |s: &str| float_or_array(&s.parse::<toml::Table>().unwrap()["v"]);
    assert_eq!(v("v = 2.5"), [2.5]);
    assert_eq!(v("v = 3"), [3.0]);
    assert_eq!(v("v = [1, [2.5, 3]]"), [1.0, 2.5, 3.0]);
    assert!(v("v = \"x\"").is_empty());
}

#[test]
fn line_and_column_count_characters_from_one() {
    let s = Source::new("f.toml", "aé\nb");
    assert_eq!(s.line_col(0), (1, 1));
    assert_eq!(s.line_col(1), (1, 2));
    // Inside the two bytes of é: the position of é.
    assert_eq!(s.line_col(2), (1, 2));
    assert_eq!(s.line_col(3), (1, 3));
    assert_eq!(s.line_col(4), (2, 1));
    assert_eq!(s.line_col(100), (2, 2), "past the end: the end");
    let s = Source::new("g.toml", "ééé");
    assert_eq!(s.line_col(5), (1, 3));
    let d = s.diag(4, "bad");
    assert_eq!(
        d,
        Diagnostic {
            file: "g.toml".into(),
            line: 1,
            col: 3,
            message: "bad".into()
        }
    );
    assert_eq!(d.to_string(), "g.toml:1:3: bad");
    let two = Diagnostics(vec![d.clone(), Source::new("h", "x\ny").diag(2, "worse")]);
    assert_eq!(two.to_string(), "g.toml:1:3: bad\nh:2:1: worse");
    assert_eq!(Diagnostics::from(d.clone()), Diagnostics(vec![d]));
}

#[test]
fn did_you_mean_accepts_up_to_a_third_of_the_word_at_least_two() {
    assert_eq!(did_you_mean("kitten", ["sittin"]), Some("sittin"));
    assert_eq!(did_you_mean("kitten", ["sitting"]), None, "distance 3 > 2");
    assert_eq!(
        did_you_mean("flaw", ["lawn", "flow"]),
        Some("flow"),
        "the closest wins"
    );
    assert_eq!(did_you_mean("flaw", ["lawn"]), Some("lawn"));
    // 12 characters: up to 4 edits.
    assert_eq!(
        did_you_mean("abcdefghijkl", ["abcdefghwxyz"]),
        Some("abcdefghwxyz")
    );
    assert_eq!(did_you_mean("abcdefghijkl", ["abcdefgvwxyz"]), None);
    assert_eq!(did_you_mean("", ["ab"]), Some("ab"));
    assert_eq!(did_you_mean("ab", ["", "abc"]), Some("abc"));
    assert_eq!(
        did_you_mean("gain", ["gian", "gains", "gin", "sum"]),
        Some("gains")
    );
    assert_eq!(did_you_mean("abcd", ["abdc"]), Some("abdc"));
    assert_eq!(did_you_mean("abcd", ["dcba"]), None);
    assert_eq!(did_you_mean("xyzw", ["xyzwuv"]), Some("xyzwuv"));
    assert_eq!(did_you_mean("xyzwuv", ["xyzw"]), Some("xyzw"));
    assert_eq!(did_you_mean("xyzwuv", ["xy"]), None);
}

#[test]
fn hints_suggest_or_list_a_few_choices() {
    assert_eq!(hint("gian", ["gain", "sum"]), " (did you mean `gain`?)");
    assert_eq!(
        hint("zzzzzz", ["gain", "sum"]),
        " (expected one of: gain, sum)"
    );
    let many: Vec<String> = (0..13).map(|i| format!("choice{i}")).collect();
    let refs: Vec<&str> = many.iter().map(String::as_str).collect();
    assert_eq!(hint("zzzzzzzzzzzz", refs.iter().copied()), "");
    assert!(
        hint("zzzzzzzzzzzz", refs[..12].iter().copied()).starts_with(" (expected one of: choice0,")
    );
    assert_eq!(hint("zz", std::iter::empty::<&str>()), "");
}

#[test]
fn a_schema_serialises_its_default_and_bounds() {
    let s = serde_json::to_value(ParamSpec::float("k", 1.5, "s", "gain").gt(0.0)).unwrap();
    assert_eq!(s["default"], 1.5);
    assert_eq!(s["bounds"]["gt"], 0.0);
    assert_eq!(
        (s["name"].as_str(), s["kind"].as_str()),
        (Some("k"), Some("float"))
    );
    let none = serde_json::to_value(ParamSpec::declare("o", &None::<f64>, "", "opt")).unwrap();
    assert!(
        none["default"].is_null() && none.get("bounds").is_none(),
        "{none}"
    );
}
