//! The GUID: a hash of the interface, so that it changes whenever the interface does.

use crate::Interface;
use fnv::FnvHasher;
use std::fmt::Write as _;
use std::hash::Hasher as _;

impl Interface {
    /// GUID derived from the interface: model identifier and, for every variable, its name,
    /// type, causality, variability and value reference. Start values, units and descriptions
    /// do not enter, so re-packaging with other start values keeps the binary's GUID valid.
    pub fn guid(&self) -> String {
        let mut text = String::new();
        let _ = write!(text, "fmi2|{}|{}", self.model.model_identifier, self.model.version);
        for (vr, v) in self.variables.iter().enumerate() {
            let _ = write!(text, "|{vr}:{}:{}:{}:{}", v.name, v.ty.as_str(), v.causality.as_str(), v.variability().as_str());
        }
        let a = fnv1a64(text.as_bytes(), 0xcbf29ce484222325);
        let b = fnv1a64(text.as_bytes(), 0x84222325cbf29ce4 ^ a.rotate_left(17));
        let h = ((a as u128) << 64) | b as u128;
        let hex = format!("{h:032x}");
        format!("{{{}-{}-{}-{}-{}}}", &hex[0..8], &hex[8..12], &hex[12..16], &hex[16..20], &hex[20..32])
    }
}

/// FNV-1a, 64 bit, from the state `seed` (the standard offset basis 0xcbf29ce484222325 for
/// the first half of the GUID).
fn fnv1a64(bytes: &[u8], seed: u64) -> u64 {
    let mut h = FnvHasher::with_key(seed);
    h.write(bytes);
    h.finish()
}

#[cfg(test)]
mod tests {
    use super::fnv1a64;

    /// The published FNV-1a 64 test vectors (offset basis 0xcbf29ce484222325).
    #[test]
    fn fnv1a64_gives_the_published_values() {
        assert_eq!(fnv1a64(b"", 0xcbf29ce484222325), 0xcbf29ce484222325);
        assert_eq!(fnv1a64(b"a", 0xcbf29ce484222325), 0xaf63dc4c8601ec8c);
        assert_eq!(fnv1a64(b"foobar", 0xcbf29ce484222325), 0x85944171f73967e8);
    }
}
