//! The documentation's pipeline examples are valid pipelines.

use super::*;

/// The ```toml blocks of a Markdown file.
fn toml_blocks(md: &str) -> Vec<String> {
    crate::common::fenced_blocks(md, "toml")
}

#[test]
fn documented_pipelines_validate_and_run() {
    let readme = toml_blocks("README.md");
    let format = toml_blocks("docs/pipeline-format.md");
    assert!(!readme.is_empty() && format.len() >= 2);
    // The format page's second example overlays its first.
    let cases = [
        ("readme", readme[0].clone()),
        ("format", format[0].clone()),
        ("format-variants", format[0].clone() + &format[1]),
    ];
    let dir = scratch("docs");
    for (name, text) in cases {
        let file = dir.join(format!("{name}.toml"));
        std::fs::write(&file, &text).unwrap();
        let out = servoflow!("validate", &file);
        out.expect_code(0, &format!("validate of the {name} example"));
        let variants: Vec<String> = text
            .lines()
            .filter_map(|l| l.strip_prefix("[variants."))
            .filter_map(|l| l.split(['.', ']']).next().map(str::to_string))
            .collect();
        for v in std::iter::once(None).chain(variants.iter().map(Some)) {
            let out_dir = dir.join(format!("{name}-{}", v.map_or("base", |v| v.as_str())));
            let mut args: Vec<std::ffi::OsString> = vec!["run".into(), file.clone().into()];
            if let Some(v) = v {
                args.extend(["--variant".into(), v.into()]);
            }
            args.extend(["--quiet".into(), "--out".into(), out_dir.into()]);
            servoflow(&args).expect_code(0, &format!("run of the {name} example, variant {v:?}"));
        }
    }
}
