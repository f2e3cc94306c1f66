//! Small declarative macros shared by the workspace's crates.

/// `impl From<Inner> for Enum` for each one-field variant `Enum::Variant(Inner)` named.
///
/// ```
/// enum Shape { Circle(f64), Label(String) }
/// embodied_core::enum_from!(Shape { Circle(f64), Label(String) });
/// assert!(matches!(Shape::from(2.0), Shape::Circle(r) if r == 2.0));
/// ```
#[macro_export]
macro_rules! enum_from {
    ($enum:ident { $($variant:ident($inner:ty)),* $(,)? }) => {$(
        impl From<$inner> for $enum {
            fn from(inner: $inner) -> Self {
                $enum::$variant(inner)
            }
        }
    )*};
}
