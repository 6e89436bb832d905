//! The declaration macros: [`params!`](crate::params!) (a block's parameter struct, its defaults
//! and its schema, written once) and [`choice!`](crate::choice!) (a choice parameter as an enum).

/// Declares a block's parameter struct once: each field with its doc line, default, unit and
/// bounds. Expands to the struct (serde, unknown keys rejected), its [`Params`] schema and its
/// `Default`. Bounds, in this order, all optional: `unit = "…"`, `min = x` (≥), `gt = x` (>),
/// `max = x` (≤), `lt = x` (<), `max_len = n` (array elements).
///
/// ```
/// servoflow_core::params! {
///     /// Parameters of a saturating gain.
///     pub struct MyParams {
///         /// the gain
///         k: f64 = 1.0, unit = "out/in";
///         /// output limit
///         limit: f64 = 10.0, unit = "out", gt = 0.0;
///         /// taps of a filter
///         taps: Vec<f64> = vec![1.0], max_len = 64;
///     }
/// }
/// use servoflow_core::params::Params;
/// let schema = MyParams::schema();
/// assert_eq!(schema[1].name, "limit");
/// assert_eq!(schema[1].unit, "out");
/// assert_eq!(schema[0].doc, "the gain");
/// assert_eq!(MyParams::default().limit, 10.0);
/// ```
#[macro_export]
macro_rules! params {
    (
        $(#[$m:meta])*
        $vis:vis struct $name:ident {
            $(
                $(#[doc = $doc:literal])+
                $field:ident : $ty:ty = $default:expr
                $(, unit = $unit:literal)?
                $(, min = $min:expr)?
                $(, gt = $gt:expr)?
                $(, max = $max:expr)?
                $(, lt = $lt:expr)?
                $(, max_len = $max_len:expr)?
            );* $(;)?
        }
    ) => {
        $(#[$m])*
        #[derive(Clone, Debug)]
        $vis struct $name {
            $( $(#[doc = $doc])+ pub $field: $ty, )*
        }
        impl ::core::default::Default for $name {
            fn default() -> Self {
                $name { $( $field: $default, )* }
            }
        }
        impl $crate::params::Params for $name {
            fn schema() -> ::std::vec::Vec<$crate::params::ParamSpec> {
                ::std::vec![$(
                    $crate::params::ParamSpec::declare::<$ty>(
                        ::core::stringify!($field),
                        &$default,
                        [$($unit,)? "-"][0],
                        ::core::concat!($($doc),+).trim_ascii(),
                    )
                    $(.min($min))? $(.gt($gt))? $(.max($max))? $(.lt($lt))? $(.max_len($max_len))?
                ),*]
            }
            fn from_values(
                values: &$crate::params::ParamValues,
            ) -> ::core::result::Result<Self, ::std::string::String> {
                ::core::result::Result::Ok($name {
                    $( $field: values.field::<$ty>(::core::stringify!($field))?, )*
                })
            }
        }
    };
}

/// Declares a choice parameter as an enum: each variant with its doc line and its TOML string.
/// The first variant listed is not implicitly the default: [`params!`] names the default.
///
/// ```
/// servoflow_core::choice! {
///     /// How the pole is discretised.
///     pub enum Discretisation {
///         /// forward Euler
///         Euler = "euler",
///         /// zero-order hold
///         Zoh = "zoh",
///     }
/// }
/// assert_eq!(Discretisation::Zoh.name(), "zoh");
/// assert_eq!(Discretisation::NAMES, ["euler", "zoh"]);
/// ```
#[macro_export]
macro_rules! choice {
    (
        $(#[$m:meta])*
        $vis:vis enum $name:ident {
            $( $(#[doc = $doc:literal])+ $var:ident = $s:literal ),+ $(,)?
        }
    ) => {
        $(#[$m])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        $vis enum $name {
            $( $(#[doc = $doc])+ $var, )+
        }
        impl $name {
            /// Every choice as written in TOML, in declaration order.
            pub const NAMES: &'static [&'static str] = &[$($s),+];
            /// This choice as written in TOML.
            pub fn name(&self) -> &'static str {
                match self { $( $name::$var => $s, )+ }
            }
        }
        impl $crate::params::ParamType for $name {
            fn kind() -> $crate::params::ParamKind {
                $crate::params::ParamKind::Choice(Self::NAMES.to_vec())
            }
            fn to_toml(&self) -> ::core::option::Option<$crate::__toml::Value> {
                ::core::option::Option::Some($crate::__toml::Value::String(self.name().into()))
            }
            fn from_toml(
                v: &$crate::__toml::Value,
            ) -> ::core::result::Result<Self, ::std::string::String> {
                match v.as_str() {
                    $( ::core::option::Option::Some($s) => ::core::result::Result::Ok($name::$var), )+
                    _ => ::core::result::Result::Err(::std::format!(
                        "expected one of {:?}, found {}", Self::NAMES, v
                    )),
                }
            }
        }
    };
}
