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

/// A config value that cannot run: one line naming the key and what is wrong.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigError(pub String);

impl ConfigError {
    /// An error with this message.
    pub fn new(message: impl Into<String>) -> Self {
        Self(message.into())
    }
}

impl std::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ConfigError {}

/// Most transitions a replay buffer, a rollout or a minibatch may hold [count]: past it the
/// memory alone (hundreds of GB) would end the run, so such a config is refused up front.
pub const MAX_TRANSITIONS: usize = 100_000_000;
/// Widest hidden layer [units] and most hidden layers a network may have.
pub const MAX_WIDTH: usize = 16_384;
/// See [`MAX_WIDTH`].
pub const MAX_LAYERS: usize = 16;

/// Checks a network's hidden widths against [`MAX_WIDTH`] and [`MAX_LAYERS`].
pub fn check_hidden(sec: &str, hidden: &[usize]) -> Result<(), ConfigError> {
    if hidden.is_empty() || hidden.contains(&0) {
        return Err(ConfigError(format!("{sec}.hidden must list positive widths, got {hidden:?}")));
    }
    if hidden.len() > MAX_LAYERS || hidden.iter().any(|&w| w > MAX_WIDTH) {
        return Err(ConfigError(format!("{sec}.hidden allows at most {MAX_LAYERS} layers of at most {MAX_WIDTH} units, got {hidden:?}")));
    }
    Ok(())
}

/// The checks every actor-critic section shares: γ ∈ [0, 1], τ ∈ (0, 1], positive learning
/// rates, positive hidden widths, a non-negative gradient-norm clip.
pub fn check_common(sec: &str, gamma: f32, tau: f32, lrs: &[f32], hidden: &[usize], clip: f32) -> Result<(), ConfigError> {
    let bad = |m: String| Err(ConfigError(m));
    if !(0.0..=1.0).contains(&gamma) {
        return bad(format!("{sec}.gamma must lie in [0, 1], got {gamma}"));
    }
    if !(tau > 0.0 && tau <= 1.0) {
        return bad(format!("{sec}.tau must lie in (0, 1], got {tau}"));
    }
    if lrs.iter().any(|lr| !(lr.is_finite() && *lr > 0.0)) {
        return bad(format!("{sec} learning rates must be positive, got {lrs:?}"));
    }
    check_hidden(sec, hidden)?;
    if !(clip.is_finite() && clip >= 0.0) {
        return bad(format!("{sec}.max_grad_norm must be non-negative, got {clip}"));
    }
    Ok(())
}
