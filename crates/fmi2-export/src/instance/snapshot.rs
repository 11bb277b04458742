//! FMU states: what fmi2GetFMUstate saves and fmi2SetFMUstate restores, and their bytes
//! (fmi2SerializeFMUstate): a tag, the GUID, an FNV-1a 64 checksum and the bincode payload.

use super::{Instance, State, R};
use crate::{Model, Variables};
use serde::{Deserialize, Serialize};

/// What `fmi2GetFMUstate` saves and `fmi2SetFMUstate` restores.
#[derive(Clone, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Snapshot<M: Model> {
    pub model: M,
    pub vars: M::Vars,
    pub time: f64,
    pub state: State,
    pub dirty: bool,
    pub start_time: f64,
    pub stop_time: Option<f64>,
}

const SERIAL_MAGIC: &[u8; 8] = b"FMI2MGLV";

impl<M: Model> Instance<M> {
    pub fn snapshot(&self) -> Snapshot<M> {
        Snapshot {
            model: self.model.clone(),
            vars: self.vars.clone(),
            time: self.time,
            state: self.state,
            dirty: self.dirty,
            start_time: self.start_time,
            stop_time: self.stop_time,
        }
    }

    pub fn restore(&mut self, s: &Snapshot<M>) {
        self.model = s.model.clone();
        self.vars = s.vars.clone();
        self.time = s.time;
        self.state = s.state;
        self.dirty = s.dirty;
        self.start_time = s.start_time;
        self.stop_time = s.stop_time;
        self.last_successful_time = s.time;
    }

    pub fn owns(&self, p: *mut Snapshot<M>) -> bool {
        self.saved.contains(&p)
    }

    pub fn serialize(&self, s: &Snapshot<M>) -> R<Vec<u8>> {
        let mut out = Vec::with_capacity(256);
        out.extend_from_slice(SERIAL_MAGIC);
        out.extend_from_slice(&(M::Vars::GUID.len() as u32).to_le_bytes());
        out.extend_from_slice(M::Vars::GUID.as_bytes());
        let sum_at = out.len();
        out.extend_from_slice(&[0u8; 8]);
        bincode::serialize_into(&mut out, s).map_err(|e| format!("fmi2SerializeFMUstate: {e}"))?;
        let sum = fnv1a64(&out[sum_at + 8..]);
        out[sum_at..sum_at + 8].copy_from_slice(&sum.to_le_bytes());
        Ok(out)
    }

    pub fn deserialize(&self, bytes: &[u8]) -> R<Snapshot<M>> {
        let bad = |why: &str| Err(format!("fmi2DeSerializeFMUstate: {why}"));
        if bytes.len() < 12 || &bytes[..8] != SERIAL_MAGIC {
            return bad("the bytes are not an FMU state serialized by this FMU");
        }
        let n = u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize;
        if bytes.len() < 12 + n || &bytes[12..12 + n] != M::Vars::GUID.as_bytes() {
            return bad(&format!("the state was serialized by another FMU or version (this one is {})", M::Vars::GUID));
        }
        let rest = &bytes[12 + n..];
        if rest.len() < 8 {
            return bad("the bytes are truncated");
        }
        let (sum, payload) = rest.split_at(8);
        if u64::from_le_bytes(sum.try_into().unwrap()) != fnv1a64(payload) {
            return bad("checksum mismatch: the bytes were corrupted or truncated");
        }
        match bincode::deserialize::<Snapshot<M>>(payload) {
            Ok(s) => Ok(s),
            Err(e) => bad(&format!("corrupt state: {e}")),
        }
    }

    /// Free every FMU state still held (on fmi2FreeInstance).
    pub fn free_all_states(&mut self) {
        for p in self.saved.drain(..) {
            // SAFETY: every pointer in `saved` came from Box::into_raw and is freed once.
            unsafe { drop(Box::from_raw(p)) };
        }
    }
}

/// FNV-1a, 64 bit: detects corrupted or truncated serialized FMU states before they are
/// decoded (a flipped bit must not become a plausible but wrong state).
fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h = fnv::FnvHasher::default();
    std::hash::Hasher::write(&mut h, bytes);
    std::hash::Hasher::finish(&h)
}

#[cfg(test)]
mod tests {
    use super::fnv1a64;

    /// The checksum is FNV-1a 64 (the published test vectors): FMU states serialized by an
    /// earlier build still read back.
    #[test]
    fn checksum_is_fnv1a64() {
        assert_eq!(fnv1a64(b""), 0xcbf29ce484222325);
        assert_eq!(fnv1a64(b"a"), 0xaf63dc4c8601ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x85944171f73967e8);
    }
}
