//! Damage to a byte buffer for the log readers' robustness tests: bit flips, deletions,
//! insertions and truncation at a position the test chooses, with the damaged range reported;
//! the real logs in tests/data they damage, and the byte-accounting check every reader passes.
//!
//! Included with `#[path = "support/damage.rs"] mod damage;`.

use proptest::prelude::*;

/// The test logs (copies of the shared flights, see tests/data/README.md).
pub const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data");

/// The bytes of one test log.
pub fn read_file(name: &str) -> Vec<u8> {
    std::fs::read(format!("{DATA}/{name}")).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Every input byte was read, and each is either in a kept record or counted as skipped;
/// `detail` says what the reader did (resyncs, counters) when it is not.
pub fn check_bytes_accounted(bytes: u64, kept: u64, skipped: u64, input_len: usize, detail: &str) {
    assert_eq!(bytes, input_len as u64, "every byte read");
    assert_eq!(kept + skipped, bytes, "every byte accounted for: {detail}");
}

#[derive(Debug, Clone)]
pub enum Damage {
    Flip { mask: u8 },
    Delete { len: usize },
    Insert { junk: Vec<u8> },
    Truncate,
}

impl Damage {
    /// The damaged copy of `b` and the damaged range [lo, hi) in `b`'s coordinates.
    pub fn apply(&self, b: &[u8], at: usize) -> (Vec<u8>, usize, usize) {
        let mut out = b.to_vec();
        match self {
            Damage::Flip { mask } => {
                out[at] ^= mask;
                (out, at, at + 1)
            }
            Damage::Delete { len } => {
                let end = (at + len).min(b.len());
                out.drain(at..end);
                (out, at, end)
            }
            Damage::Insert { junk } => {
                out.splice(at..at, junk.iter().copied());
                (out, at, at)
            }
            Damage::Truncate => {
                out.truncate(at);
                (out, at, usize::MAX)
            }
        }
    }
}

pub fn damage() -> impl Strategy<Value = Damage> {
    prop_oneof![
        4 => (1_u8..=255).prop_map(|mask| Damage::Flip { mask }),
        3 => (1_usize..400).prop_map(|len| Damage::Delete { len }),
        3 => proptest::collection::vec(any::<u8>(), 1..300).prop_map(|junk| Damage::Insert { junk }),
        1 => Just(Damage::Truncate),
    ]
}
