//! The run key and the tag every message carries.
//!
//! Zenoh lets anyone who reaches a session's endpoint publish on any key
//! expression (iceoryx2 refuses a second publisher; Zenoh has no such
//! notion), and validation ([`swarm_ipc::validate`]) cannot tell an honest
//! plan from a forged one that is just as consistent: anyone who reads the
//! state broadcast can compute a valid plan with other modes. So every
//! message carries, as its Zenoh attachment, the tag
//!
//! ```text
//! tag = SipHash-2-4-128_K(key expression || 0x00 || payload)
//! ```
//!
//! under the run's 128-bit key `K` (SipHash is a keyed pseudo-random
//! function built for short messages; Aumasson and Bernstein, 2012), and a
//! receiver drops a message whose tag does not match before looking at it.
//! The key expression is in the tag, so a plan cannot be moved to another
//! agent's key. A replayed message is an old one, which the clock's step
//! checks discard. Every process of a run holds the same key: the tag keeps
//! out whoever does not (a forger on the network), not a misbehaving
//! process of the run.
//!
//! The key file is 32 hex digits (16 bytes) on one line, e.g. from `od -An
//! -tx1 -N16 /dev/urandom | tr -d ' \n'`; `swarm run` writes a fresh one
//! per run (mode 0600). Messages are authenticated, not encrypted.

use core::hash::Hasher;
use siphasher::sip128::{Hasher128, SipHasher24};
use std::path::Path;

use crate::ZenohError;

/// Bytes of a tag.
pub const TAG_LEN: usize = 16;

/// A run's 128-bit key.
#[derive(Clone, PartialEq, Eq)]
pub struct RunKey([u8; 16]);

impl core::fmt::Debug for RunKey {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("RunKey(..)")
    }
}

impl RunKey {
    /// The key with these bytes.
    pub const fn from_bytes(bytes: [u8; 16]) -> RunKey {
        RunKey(bytes)
    }

    /// Parses 32 hex digits (surrounding whitespace allowed).
    pub fn from_hex(text: &str) -> Result<RunKey, String> {
        let t = text.trim();
        if t.len() != 32 || !t.bytes().all(|b| b.is_ascii_hexdigit()) {
            return Err(format!(
                "expected 32 hex digits (a 128-bit key), found {} characters",
                t.len()
            ));
        }
        let mut k = [0u8; 16];
        for (i, b) in k.iter_mut().enumerate() {
            *b = u8::from_str_radix(&t[2 * i..2 * i + 2], 16)
                .map_err(|e| format!("bad hex digit: {e}"))?;
        }
        Ok(RunKey(k))
    }

    /// The key as 32 hex digits.
    pub fn to_hex(&self) -> String {
        self.0.iter().map(|b| format!("{b:02x}")).collect()
    }

    /// Reads a key file (see the module doc).
    pub fn from_file(path: &Path) -> Result<RunKey, ZenohError> {
        let text = std::fs::read_to_string(path).map_err(|e| ZenohError::KeyFile {
            path: path.to_path_buf(),
            why: e.to_string(),
        })?;
        RunKey::from_hex(&text).map_err(|why| ZenohError::KeyFile {
            path: path.to_path_buf(),
            why,
        })
    }

    /// The tag of `payload` published on `key_expr`.
    pub fn tag(&self, key_expr: &str, payload: &[u8]) -> [u8; TAG_LEN] {
        let mut h = SipHasher24::new_with_key(&self.0);
        h.write(key_expr.as_bytes());
        h.write(&[0]);
        h.write(payload);
        h.finish128().as_bytes()
    }

    /// Whether `tag` is the tag of `payload` on `key_expr` (in constant
    /// time in the tag's bytes).
    pub fn verify(&self, key_expr: &str, payload: &[u8], tag: Option<&[u8]>) -> bool {
        let Some(tag) = tag else {
            return false;
        };
        if tag.len() != TAG_LEN {
            return false;
        }
        let want = self.tag(key_expr, payload);
        want.iter().zip(tag).fold(0u8, |acc, (a, b)| acc | (a ^ b)) == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hex_round_trip_and_bad_keys_are_refused() {
        let k = RunKey::from_hex("00112233445566778899aabbccddeeff\n").unwrap();
        assert_eq!(k.to_hex(), "00112233445566778899aabbccddeeff");
        assert!(RunKey::from_hex("0011").is_err());
        assert!(RunKey::from_hex("zz112233445566778899aabbccddeeff").is_err());
        assert!(RunKey::from_hex(&"0".repeat(64)).is_err());
    }

    #[test]
    fn a_tag_binds_key_payload_and_key_expression() {
        let k = RunKey::from_bytes([7; 16]);
        let t = k.tag("swarm/r/plan/1", b"plan");
        assert!(k.verify("swarm/r/plan/1", b"plan", Some(&t)));
        assert!(
            !k.verify("swarm/r/plan/2", b"plan", Some(&t)),
            "moved to another key"
        );
        assert!(
            !k.verify("swarm/r/plan/1", b"plaN", Some(&t)),
            "payload changed"
        );
        assert!(!k.verify("swarm/r/plan/1", b"plan", None), "no tag");
        assert!(
            !k.verify("swarm/r/plan/1", b"plan", Some(&t[..8])),
            "short tag"
        );
        let other = RunKey::from_bytes([8; 16]);
        assert!(
            !other.verify("swarm/r/plan/1", b"plan", Some(&t)),
            "another key"
        );
        // The boundary between key expression and payload is fixed.
        assert_ne!(k.tag("ab", b"c"), k.tag("a", b"bc"));
    }
}
