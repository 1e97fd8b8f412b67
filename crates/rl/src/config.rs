//! Documented configuration structs.
//!
//! [`config_struct!`] declares a struct whose every field has a doc line and a default. It
//! derives serde with unknown keys rejected, and records each field's doc line in `FIELDS`,
//! so the CLI's `--help`, the saved `config.toml` and the code share one text.

/// One documented configuration key.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldDoc {
    /// Key name.
    pub name: &'static str,
    /// The field's doc comment.
    pub doc: &'static str,
}

/// Declares a configuration struct; see the module docs.
#[macro_export]
macro_rules! config_struct {
    (
        $(#[doc = $sdoc:literal])*
        pub struct $name:ident {
            $( $(#[doc = $doc:literal])+ pub $field:ident : $ty:ty = $default:expr, )*
        }
    ) => {
        $(#[doc = $sdoc])*
        #[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
        #[serde(deny_unknown_fields, default)]
        pub struct $name {
            $( $(#[doc = $doc])+ pub $field: $ty, )*
        }
        impl Default for $name {
            fn default() -> Self {
                Self { $( $field: $default, )* }
            }
        }
        impl $name {
            /// Every key with its doc line, in declaration order.
            pub const FIELDS: &'static [$crate::config::FieldDoc] = &[
                $( $crate::config::FieldDoc { name: stringify!($field), doc: concat!($($doc),+) }, )*
            ];
        }
    };
}
