//! Enums of values named by lowercase words (a readout's features, a run's backend...):
//! one parser and one error text for every enum a user spells.

/// Declares an enum of named values: `ALL`, `NAMES`, `name`, `parse` (its error names
/// the config key, the value and the names allowed), `Display` and `Serialize` as the name.
macro_rules! named_enum {
    (
        $(#[$meta:meta])*
        pub enum $name:ident for $key:literal {
            $($(#[$vmeta:meta])* $variant:ident = $text:literal),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum $name {
            $($(#[$vmeta])* $variant),+
        }

        impl $name {
            /// Every value, in the order help texts list them.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];
            /// The names, as files, flags and parameters spell them.
            pub const NAMES: &'static [&'static str] = &[$($text),+];

            /// The name.
            pub fn name(self) -> &'static str {
                match self {
                    $($name::$variant => $text),+
                }
            }

            /// Parses a name.
            ///
            /// # Errors
            #[doc = concat!("[`Error::InvalidParameter`](crate::Error) naming `", $key, "`.")]
            pub fn parse(s: &str) -> $crate::Result<Self> {
                Self::parse_as($key, s)
            }

            /// Parses a name given for `key`.
            ///
            /// # Errors
            /// [`Error::InvalidParameter`](crate::Error) naming `key` and the names allowed.
            pub fn parse_as(key: &str, s: &str) -> $crate::Result<Self> {
                match s {
                    $($text => Ok($name::$variant),)+
                    _ => Err($crate::Error::invalid(key, s, &$crate::named::one_of(Self::NAMES))),
                }
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.name())
            }
        }

        impl serde::Serialize for $name {
            fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
                s.serialize_str(self.name())
            }
        }
    };
}

/// `one of a, b, c`: the allowed-values text of a name.
pub fn one_of(names: &[&str]) -> String {
    format!("one of {}", names.join(", "))
}
pub(crate) use named_enum;
