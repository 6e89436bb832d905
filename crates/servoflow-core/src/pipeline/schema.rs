//! The key schema: the keys each section of a pipeline file accepts, in one table, and the one
//! check that reports any other key with a "did you mean" hint.

use crate::diag::hint;
use crate::doc::Node;

use super::syntax::Ctx;

/// The closed set of keys of one kind of table, and how an unknown key is reported:
/// "unknown `noun` `name``place`" (e.g. "unknown key `dtt` in [run]").
#[derive(Clone, Copy, Debug)]
pub struct Section {
    /// What an entry is called ("key", "section", "metric", "distribution").
    pub noun: &'static str,
    /// Where it is (" in [run]"), or empty.
    pub place: &'static str,
    /// Every accepted key, in documentation order.
    pub keys: &'static [&'static str],
}

/// The top level of a pipeline file.
pub const TOP: Section = Section {
    noun: "section",
    place: "",
    keys: &[
        "params",
        "run",
        "blocks",
        "wire",
        "loop",
        "metrics",
        "record",
        "ablate",
        "variants",
        "distributions",
    ],
};

/// `[record]`.
pub const RECORD: Section = Section {
    noun: "key",
    place: " in [record]",
    keys: &["signals"],
};

/// `[run]`.
pub const RUN: Section = Section {
    noun: "key",
    place: " in [run]",
    keys: &["dt", "duration", "seed"],
};

/// One `[[wire]]`.
pub const WIRE: Section = Section {
    noun: "key",
    place: " in [[wire]]",
    keys: &["from", "to", "delay"],
};

/// One `[[loop]]`.
pub const LOOP: Section = Section {
    noun: "key",
    place: " in [[loop]]",
    keys: &[
        "blocks",
        "policy",
        "wire",
        "tolerance",
        "max_iterations",
        "on_nonconvergence",
        "name",
    ],
};

/// One `[variants.NAME]` overlay.
pub const VARIANT: Section = Section {
    noun: "key",
    place: " in a variant",
    keys: &[
        "description",
        "params",
        "remove_blocks",
        "blocks",
        "remove_wires",
        "wire",
        "loop",
        "metrics",
    ],
};

/// `[ablate]`.
pub const ABLATE: Section = Section {
    noun: "key",
    place: " in [ablate]",
    keys: &["baseline"],
};

/// The kinds a `[distributions]` entry may have.
pub const DISTRIBUTIONS: Section = Section {
    noun: "distribution",
    place: "",
    keys: &[
        "uniform",
        "normal",
        "scale_uniform",
        "scale_normal",
        "choice",
    ],
};

impl Section {
    /// Whether `name` is one of the section's keys.
    pub fn accepts(&self, name: &str) -> bool {
        self.keys.contains(&name)
    }

    /// Reports `name` (at `span`) if the section does not accept it; returns whether it does.
    pub(super) fn check_key(
        &self,
        cx: &mut Ctx,
        name: &str,
        span: &std::ops::Range<usize>,
    ) -> bool {
        if self.accepts(name) {
            return true;
        }
        cx.err(
            span,
            format!(
                "unknown {} `{name}`{}{}",
                self.noun,
                self.place,
                hint(name, self.keys.iter().copied())
            ),
        );
        false
    }

    /// Reports every key of the table `node` that the section does not accept (nothing if `node`
    /// is not a table).
    pub(super) fn check_table(&self, cx: &mut Ctx, node: &Node) {
        for (k, _) in node.as_table().into_iter().flatten() {
            self.check_key(cx, &k.name, &k.span);
        }
    }
}
