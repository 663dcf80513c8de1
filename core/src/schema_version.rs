//! The message format version every JSON object of the contract carries
//! (`"v": 1`), here so that the thresholds, which carry it too, need no
//! JSON to build.

use core::fmt;

use serde::de::{self, Deserializer, Visitor};
use serde::{Deserialize, Serialize, Serializer};

/// The message format version: serialises as `1` and accepts only `1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct SchemaVersion;

impl SchemaVersion {
    /// The one version this build speaks.
    pub const CURRENT: u64 = 1;
}

impl Serialize for SchemaVersion {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_u64(Self::CURRENT)
    }
}

impl<'de> Deserialize<'de> for SchemaVersion {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct VersionVisitor;
        impl Visitor<'_> for VersionVisitor {
            type Value = SchemaVersion;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, "the message version {}", SchemaVersion::CURRENT)
            }
            fn visit_u64<E: de::Error>(self, value: u64) -> Result<SchemaVersion, E> {
                if value == SchemaVersion::CURRENT {
                    Ok(SchemaVersion)
                } else {
                    Err(E::custom(format_args!(
                        "unsupported message version {value}, this build reads version {}",
                        SchemaVersion::CURRENT
                    )))
                }
            }
            fn visit_i64<E: de::Error>(self, value: i64) -> Result<SchemaVersion, E> {
                u64::try_from(value).map_or_else(
                    |_| {
                        Err(E::custom(format_args!(
                            "unsupported message version {value}"
                        )))
                    },
                    |v| self.visit_u64(v),
                )
            }
        }
        deserializer.deserialize_u64(VersionVisitor)
    }
}

#[cfg(feature = "std")]
impl schemars::JsonSchema for SchemaVersion {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "SchemaVersion".into()
    }
    fn inline_schema() -> bool {
        true
    }
    fn json_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
        schemars::json_schema!({ "type": "integer", "const": 1, "description": "Message format version" })
    }
}
