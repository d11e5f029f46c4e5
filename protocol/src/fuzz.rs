//! Mutated byte strings for robustness tests of every decoder of untrusted bytes (envelopes,
//! weights, checkpoints, replay snapshots): start from a valid encoding and damage it the
//! ways a fuzzer does (bit flips, boundary values, forged lengths, cuts, splices), from a
//! seed, so a failure can be replayed.

/// A seeded generator of mutations (xorshift64*: no dependency, the same sequence on every
/// platform).
#[derive(Debug, Clone)]
pub struct Mutator {
    state: u64,
}

/// Values that sit on decoders' boundaries: zero, sign bits, the largest lengths, and
/// bincode's varint markers (251 = u16, 252 = u32, 253 = u64, 254 = u128 follows).
const INTERESTING_BYTES: [u8; 10] = [0, 1, 0x7f, 0x80, 0xfb, 0xfc, 0xfd, 0xfe, 0xff, 0x40];

impl Mutator {
    /// A generator whose whole sequence is fixed by `seed`.
    pub fn new(seed: u64) -> Self {
        Mutator {
            state: seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1,
        }
    }

    /// The next pseudo-random 64 bits.
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.state;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.state = x;
        x.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    /// A number in `0..n` (`n` > 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }

    /// `len` random bytes.
    pub fn bytes(&mut self, len: usize) -> Vec<u8> {
        (0..len).map(|_| self.next_u64() as u8).collect()
    }

    /// `valid` damaged by 1 to 4 mutations.
    pub fn mutate(&mut self, valid: &[u8]) -> Vec<u8> {
        let mut bytes = valid.to_vec();
        for _ in 0..1 + self.below(4) {
            self.mutate_once(&mut bytes);
        }
        bytes
    }

    fn mutate_once(&mut self, bytes: &mut Vec<u8>) {
        if bytes.is_empty() {
            let n = self.below(64);
            bytes.extend(self.bytes(n));
            return;
        }
        let at = self.below(bytes.len());
        match self.below(9) {
            // One bit.
            0 => bytes[at] ^= 1 << self.below(8),
            // A boundary byte.
            1 => bytes[at] = INTERESTING_BYTES[self.below(INTERESTING_BYTES.len())],
            // A forged length or count: 8 bytes of a huge or boundary value.
            2 => {
                let value: u64 = match self.below(4) {
                    0 => u64::MAX,
                    1 => 1 << (16 + self.below(48)),
                    2 => u32::MAX as u64,
                    _ => self.next_u64(),
                };
                let n = (bytes.len() - at).min(8);
                bytes[at..at + n].copy_from_slice(&value.to_le_bytes()[..n]);
            }
            // A varint marker followed by a huge value.
            3 => {
                let end = (at + 9).min(bytes.len());
                bytes[at] = 0xfd;
                bytes[at + 1..end].fill(0xff);
            }
            // Cut the tail.
            4 => bytes.truncate(at),
            // Delete a range.
            5 => {
                let end = (at + 1 + self.below(16)).min(bytes.len());
                bytes.drain(at..end);
            }
            // Insert random bytes.
            6 => {
                let n = 1 + self.below(16);
                let insert = self.bytes(n);
                bytes.splice(at..at, insert);
            }
            // Duplicate a range (repeated fields, doubled headers).
            7 => {
                let end = (at + 1 + self.below(32)).min(bytes.len());
                let copy = bytes[at..end].to_vec();
                bytes.splice(at..at, copy);
            }
            // Random garbage in place.
            _ => {
                let end = (at + 1 + self.below(8)).min(bytes.len());
                for b in &mut bytes[at..end] {
                    *b = self.next_u64() as u8;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_seed_fixes_the_sequence_and_mutations_change_the_input() {
        let valid: Vec<u8> = (0..100).collect();
        let a: Vec<Vec<u8>> = {
            let mut m = Mutator::new(7);
            (0..50).map(|_| m.mutate(&valid)).collect()
        };
        let b: Vec<Vec<u8>> = {
            let mut m = Mutator::new(7);
            (0..50).map(|_| m.mutate(&valid)).collect()
        };
        assert_eq!(a, b);
        assert!(a.iter().filter(|m| **m != valid).count() >= 45);
        assert!(a.iter().any(|m| m.len() < valid.len()));
        assert!(a.iter().any(|m| m.len() > valid.len()));
    }
}
