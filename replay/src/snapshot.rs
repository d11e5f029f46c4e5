//! Checkpoints: [`ReplayBuffer::write_snapshot`] / [`ReplayBuffer::read_snapshot`], and the
//! rate limiter's [`RateLimiterCounters`] with [`SampleToInsertRatio::restore`].
//!
//! A snapshot holds everything a restored buffer needs to behave bit-identically to the
//! original: config, dims, the filled rows of every array, the episode index and ring
//! positions, the counters, and the sampling RNG's state (ChaCha8 seed, stream and word
//! position), so that after a restore `sample` draws the batches the original would have drawn
//! and `insert_episode` evicts and writes the same rows.
//!
//! The layout is documented on [`ReplayBuffer::write_snapshot`].

use std::collections::VecDeque;
use std::io::{ErrorKind, Read, Write};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::buffer::EpisodeSlot;
use crate::{
    GoalStrategy, RateLimiterConfig, ReplayBuffer, ReplayConfig, ReplayDims, ReplayError,
    SampleToInsertRatio,
};

/// First bytes of every snapshot; the last byte is the format version.
const MAGIC: &[u8; 8] = b"GARLARB1";

/// Bytes of the `header` section (after the magic).
const HEADER_BYTES: u64 = 8 + 1 + 4 + 8 + 3 * 8 + 7 * 8 + 32 + 8 + 16;

/// Arrays are converted to and from bytes this many bytes at a time.
const CHUNK_BYTES: usize = 1 << 20;

/// The ChaCha word position is a 68-bit number.
const WORD_POS_LIMIT: u128 = 1 << 68;

/// A value stored as `N` little-endian bytes.
trait LeBytes<const N: usize>: Copy + Default {
    fn to_le(self) -> [u8; N];
    fn from_le(bytes: [u8; N]) -> Self;
}

macro_rules! le_bytes {
    ($($t:ty => $n:literal),*) => {
        $(impl LeBytes<$n> for $t {
            fn to_le(self) -> [u8; $n] {
                self.to_le_bytes()
            }
            fn from_le(bytes: [u8; $n]) -> Self {
                <$t>::from_le_bytes(bytes)
            }
        })*
    };
}

le_bytes!(u8 => 1, u32 => 4, u64 => 8, f32 => 4);

fn io_error(
    action: &'static str,
    section: &'static str,
) -> impl FnOnce(std::io::Error) -> ReplayError {
    move |e| ReplayError::SnapshotIo {
        action,
        section,
        source: e.into(),
    }
}

fn inconsistent(problem: impl Into<String>) -> ReplayError {
    ReplayError::SnapshotInconsistent {
        problem: problem.into(),
    }
}

/// Writes `data` as little-endian bytes, one chunk of [`CHUNK_BYTES`] per `write_all`.
fn write_array<T: LeBytes<N>, const N: usize>(
    w: &mut impl Write,
    section: &'static str,
    data: &[T],
    scratch: &mut Vec<u8>,
) -> Result<(), ReplayError> {
    for chunk in data.chunks(CHUNK_BYTES / N) {
        scratch.resize(chunk.len() * N, 0);
        let (bytes, _) = scratch.as_chunks_mut::<N>();
        for (dst, value) in bytes.iter_mut().zip(chunk) {
            *dst = value.to_le();
        }
        w.write_all(scratch).map_err(io_error("writing", section))?;
    }
    Ok(())
}

/// Fills as much of `buf` as the reader has; fewer bytes than `buf.len()` means end of data.
fn read_full(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// Reads the `count` stored elements of `section` into a vector of `len ≥ count` elements whose
/// tail is zero. The vector is reserved first (failing cleanly if it cannot be), and filled only
/// as bytes arrive, so a truncated snapshot never costs more than its actual bytes.
fn read_array<T: LeBytes<N>, const N: usize>(
    r: &mut impl Read,
    section: &'static str,
    count: usize,
    len: usize,
    scratch: &mut Vec<u8>,
) -> Result<Vec<T>, ReplayError> {
    let mut out: Vec<T> = Vec::new();
    out.try_reserve_exact(len)
        .map_err(|_| ReplayError::SnapshotTooLarge {
            section,
            bytes: len as u128 * N as u128,
        })?;
    // `len` elements fit in memory, so their byte count fits in a u64.
    let expected = count as u64 * N as u64;
    let mut got = 0_u64;
    while out.len() < count {
        let n = (count - out.len()).min(CHUNK_BYTES / N);
        scratch.resize(n * N, 0);
        let k = read_full(r, scratch).map_err(io_error("reading", section))?;
        got += k as u64;
        if k < scratch.len() {
            return Err(ReplayError::SnapshotTruncated {
                section,
                expected,
                got,
            });
        }
        let (chunks, _) = scratch.as_chunks::<N>();
        out.extend(chunks.iter().map(|c| T::from_le(*c)));
    }
    out.resize(len, T::default());
    Ok(out)
}

/// Reads a fixed-size section field by field, counting its bytes for the truncation error.
struct FieldReader<'a, R> {
    r: &'a mut R,
    section: &'static str,
    expected: u64,
    got: u64,
}

impl<R: Read> FieldReader<'_, R> {
    fn bytes<const N: usize>(&mut self) -> Result<[u8; N], ReplayError> {
        let mut b = [0_u8; N];
        let k = read_full(self.r, &mut b).map_err(io_error("reading", self.section))?;
        self.got += k as u64;
        if k < N {
            return Err(ReplayError::SnapshotTruncated {
                section: self.section,
                expected: self.expected,
                got: self.got,
            });
        }
        Ok(b)
    }

    fn u64(&mut self) -> Result<u64, ReplayError> {
        self.bytes().map(u64::from_le_bytes)
    }

    fn usize(&mut self, what: &str) -> Result<usize, ReplayError> {
        let v = self.u64()?;
        usize::try_from(v).map_err(|_| {
            inconsistent(format!(
                "{what} is {v}, beyond this machine's address space"
            ))
        })
    }
}

/// The decoded `header` section.
struct Header {
    config: ReplayConfig,
    dims: ReplayDims,
    write: usize,
    used_rows: usize,
    filled_rows: usize,
    transitions: usize,
    episodes_inserted: u64,
    transitions_inserted: u64,
    num_episodes: usize,
    rng_seed: [u8; 32],
    rng_stream: u64,
    rng_word_pos: u128,
}

fn encode_her(her: GoalStrategy) -> (u8, u32) {
    match her {
        GoalStrategy::None => (0, 0),
        GoalStrategy::Final => (1, 0),
        GoalStrategy::Future { k } => (2, k),
    }
}

fn decode_her(tag: u8, k: u32) -> Result<GoalStrategy, ReplayError> {
    match (tag, k) {
        (0, 0) => Ok(GoalStrategy::None),
        (1, 0) => Ok(GoalStrategy::Final),
        (2, k) => Ok(GoalStrategy::Future { k }),
        _ => Err(inconsistent(format!(
            "HER strategy code {tag} with k = {k} is none of none (0, k = 0), final (1, k = 0) \
             or future (2)"
        ))),
    }
}

impl Header {
    fn read(r: &mut impl Read) -> Result<Self, ReplayError> {
        let mut h = FieldReader {
            r,
            section: "header",
            expected: HEADER_BYTES,
            got: 0,
        };
        let capacity = h.usize("the capacity")?;
        let [tag] = h.bytes::<1>()?;
        let k = u32::from_le_bytes(h.bytes()?);
        let seed = h.u64()?;
        let dims = ReplayDims {
            obs_dim: h.usize("the observation length")?,
            goal_dim: h.usize("the goal length")?,
            action_dim: h.usize("the action length")?,
        };
        let write = h.usize("the write row")?;
        let used_rows = h.usize("the used row count")?;
        let filled_rows = h.usize("the filled row count")?;
        let transitions = h.usize("the transition count")?;
        let episodes_inserted = h.u64()?;
        let transitions_inserted = h.u64()?;
        let num_episodes = h.usize("the episode count")?;
        let rng_seed = h.bytes()?;
        let rng_stream = h.u64()?;
        let rng_word_pos = u128::from_le_bytes(h.bytes()?);
        let config = ReplayConfig {
            capacity,
            her: decode_her(tag, k)?,
            seed,
        };
        Ok(Self {
            config,
            dims,
            write,
            used_rows,
            filled_rows,
            transitions,
            episodes_inserted,
            transitions_inserted,
            num_episodes,
            rng_seed,
            rng_stream,
            rng_word_pos,
        })
    }

    /// Checks that the header's numbers agree with each other.
    fn check(&self) -> Result<(), ReplayError> {
        self.config
            .validate()
            .map_err(|e| inconsistent(format!("its config is invalid ({e})")))?;
        let cap = self.config.capacity;
        let (write, used, filled) = (self.write, self.used_rows, self.filled_rows);
        if filled > cap {
            return Err(inconsistent(format!(
                "{filled} filled rows exceed the capacity of {cap} rows"
            )));
        }
        if write >= cap {
            return Err(inconsistent(format!(
                "the write row {write} is outside the capacity of {cap} rows"
            )));
        }
        if filled < cap && write != filled {
            return Err(inconsistent(format!(
                "the ring has not wrapped yet ({filled} of {cap} rows filled) but its write row \
                 is {write} instead of {filled}"
            )));
        }
        if used > filled {
            return Err(inconsistent(format!(
                "{used} used rows exceed the {filled} filled rows"
            )));
        }
        if self.num_episodes > used / 2 {
            return Err(inconsistent(format!(
                "{} episodes cannot fit in {used} used rows (an episode takes at least 2)",
                self.num_episodes
            )));
        }
        if self.transitions != used - self.num_episodes {
            return Err(inconsistent(format!(
                "{} transitions held, but {} episodes in {used} rows hold {}",
                self.transitions,
                self.num_episodes,
                used - self.num_episodes
            )));
        }
        if self.episodes_inserted < self.num_episodes as u64 {
            return Err(inconsistent(format!(
                "{} episodes held but only {} ever inserted",
                self.num_episodes, self.episodes_inserted
            )));
        }
        if self.transitions_inserted < self.transitions as u64 {
            return Err(inconsistent(format!(
                "{} transitions held but only {} ever inserted",
                self.transitions, self.transitions_inserted
            )));
        }
        if self.rng_word_pos >= WORD_POS_LIMIT {
            return Err(inconsistent(format!(
                "the RNG word position {} exceeds ChaCha's 2^68",
                self.rng_word_pos
            )));
        }
        Ok(())
    }

    /// Elements of an array of `width` per row at the full capacity.
    fn full_len(&self, section: &str, width: usize) -> Result<usize, ReplayError> {
        let cap = self.config.capacity;
        cap.checked_mul(width).ok_or_else(|| {
            inconsistent(format!(
                "`{section}` of {width} values per row × {cap} rows overflows"
            ))
        })
    }
}

/// Reads the `episodes` section and checks that the episodes tile the used rows, oldest first,
/// ending at the write row.
fn read_episodes(
    r: &mut impl Read,
    h: &Header,
    scratch: &mut Vec<u8>,
) -> Result<VecDeque<EpisodeSlot>, ReplayError> {
    let n = h.num_episodes;
    let cap = h.config.capacity;
    // `check` bounded `n` by half the used rows, so this allocation is small.
    let raw: Vec<u64> = read_array(r, "episodes", 2 * n, 2 * n, scratch)?;
    let mut slots = VecDeque::with_capacity(n);
    let mut next_start: Option<usize> = None;
    let mut rows_sum = 0_u64;
    for (i, pair) in raw.chunks_exact(2).enumerate() {
        let (start, rows) = (pair[0], pair[1]);
        if start >= cap as u64 || rows < 2 || rows > cap as u64 {
            return Err(inconsistent(format!(
                "episode {i} (oldest first) of {rows} rows from row {start} does not fit the \
                 capacity of {cap} rows"
            )));
        }
        let (start, rows) = (start as usize, rows as usize);
        if let Some(expected) = next_start
            && start != expected
        {
            return Err(inconsistent(format!(
                "episode {i} (oldest first) starts at row {start}, but the one before it ends \
                 at row {expected}"
            )));
        }
        next_start = Some((start + rows) % cap);
        rows_sum += rows as u64;
        slots.push_back(EpisodeSlot { start, rows });
    }
    if rows_sum != h.used_rows as u64 {
        return Err(inconsistent(format!(
            "the episodes take {rows_sum} rows, the header says {} are used",
            h.used_rows
        )));
    }
    if let Some(end) = next_start
        && end != h.write
    {
        return Err(inconsistent(format!(
            "the newest episode ends at row {end}, but the write row is {}",
            h.write
        )));
    }
    Ok(slots)
}

/// The first non-finite value of the filled rows of a `width`-wide array, as a problem.
fn check_finite(section: &str, values: &[f32], width: usize) -> Result<(), ReplayError> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(inconsistent(format!(
            "`{section}` of row {} holds {}, and stored values are finite",
            i / width.max(1),
            values[i]
        ))),
    }
}

impl ReplayBuffer {
    /// Writes a snapshot of the whole buffer (config, dims, filled rows, episode index, ring
    /// positions, counters and sampling RNG state) to `w`; [`ReplayBuffer::read_snapshot`]
    /// restores it.
    ///
    /// Layout (every integer little-endian, every `f32` its little-endian IEEE-754 bits):
    ///
    /// | section | bytes |
    /// |---|---|
    /// | `magic` | 8: `GARLARB1` (the last byte is the format version) |
    /// | `header` | 157: the fields below |
    /// | `episodes` | per held episode, oldest first: start row `u64`, rows `u64` |
    /// | `observation`, `achieved_goal`, `desired_goal`, `action` | `filled rows × length` `f32` each |
    /// | `reward` | `filled rows` `f32` |
    /// | `terminated` | `filled rows` `u8` |
    /// | `remaining` | `filled rows` `u32` |
    ///
    /// The header holds, in order: capacity `u64`; HER strategy `u8` (0 none, 1 final,
    /// 2 future) and its `k` `u32` (0 unless future); RNG seed of the config `u64`; observation,
    /// goal and action lengths, `3 × u64`; write row, used rows, filled rows, transitions held,
    /// episodes inserted, transitions inserted and episodes held, `7 × u64`; and the RNG's
    /// state: ChaCha8 seed `[u8; 32]`, stream `u64`, word position `u128`.
    ///
    /// Only the filled rows are stored (rows `0..filled`: the ring fills from row 0 and `filled`
    /// reaches the capacity at its first wrap); a restore allocates the full capacity, as
    /// [`ReplayBuffer::new`] does. A snapshot takes
    /// `165 + 16 × episodes + filled × (4 × (obs + 2 × goal + action + 1) + 5)` bytes: 185 bytes
    /// per row for the door task.
    ///
    /// Arrays are written in 1 MiB chunks, so an unbuffered [`std::fs::File`] is fine. For a
    /// checkpoint that survives `kill -9` mid-write, write to a temporary file in the same
    /// directory, `sync_all` it, then rename it over the previous snapshot.
    ///
    /// # Errors
    /// [`ReplayError::SnapshotIo`] when the writer fails, naming the section being written.
    pub fn write_snapshot(&self, w: &mut impl Write) -> Result<(), ReplayError> {
        let (tag, k) = encode_her(self.config.her);
        let mut header = Vec::with_capacity(MAGIC.len() + HEADER_BYTES as usize);
        header.extend_from_slice(MAGIC);
        let d = self.dims;
        header.extend_from_slice(&(self.capacity as u64).to_le_bytes());
        header.push(tag);
        header.extend_from_slice(&k.to_le_bytes());
        header.extend_from_slice(&self.config.seed.to_le_bytes());
        for v in [
            d.obs_dim,
            d.goal_dim,
            d.action_dim,
            self.write,
            self.used_rows,
            self.filled_rows,
            self.transitions,
        ] {
            header.extend_from_slice(&(v as u64).to_le_bytes());
        }
        header.extend_from_slice(&self.episodes_inserted.to_le_bytes());
        header.extend_from_slice(&self.transitions_inserted.to_le_bytes());
        header.extend_from_slice(&(self.episodes.len() as u64).to_le_bytes());
        header.extend_from_slice(&self.rng.get_seed());
        header.extend_from_slice(&self.rng.get_stream().to_le_bytes());
        header.extend_from_slice(&self.rng.get_word_pos().to_le_bytes());
        debug_assert_eq!(header.len() as u64, MAGIC.len() as u64 + HEADER_BYTES);
        w.write_all(&header)
            .map_err(io_error("writing", "header"))?;

        let mut scratch = Vec::new();
        let episodes: Vec<u64> = self
            .episodes
            .iter()
            .flat_map(|s| [s.start as u64, s.rows as u64])
            .collect();
        write_array(w, "episodes", &episodes, &mut scratch)?;
        let f = self.filled_rows;
        let s = &mut scratch;
        write_array(w, "observation", &self.observation[..f * d.obs_dim], s)?;
        write_array(w, "achieved_goal", &self.achieved_goal[..f * d.goal_dim], s)?;
        write_array(w, "desired_goal", &self.desired_goal[..f * d.goal_dim], s)?;
        write_array(w, "action", &self.action[..f * d.action_dim], s)?;
        write_array(w, "reward", &self.reward[..f], s)?;
        write_array(w, "terminated", &self.terminated[..f], s)?;
        write_array(w, "remaining", &self.remaining[..f], s)?;
        w.flush()
            .map_err(io_error("flushing the writer after", "remaining"))
    }

    /// Restores a buffer written by [`ReplayBuffer::write_snapshot`]: it holds the same rows,
    /// episodes and counters, allocates the full capacity as [`ReplayBuffer::new`] does, and
    /// its `sample` and `insert_episode` continue exactly as the original's would have.
    ///
    /// Reads exactly the snapshot's bytes (anything after them stays in `r`); the reader need
    /// not be buffered. Bad input is an error, never a panic or an abort: sizes are checked
    /// against each other before anything large is allocated, and allocations are fallible.
    ///
    /// # Errors
    /// - [`ReplayError::NotASnapshot`]: the data does not start with the snapshot magic.
    /// - [`ReplayError::SnapshotTruncated`]: the data ends inside a section.
    /// - [`ReplayError::SnapshotInconsistent`]: the config, dims, ring positions, episode index,
    ///   counters or stored values contradict each other.
    /// - [`ReplayError::SnapshotTooLarge`]: the full capacity cannot be allocated.
    /// - [`ReplayError::SnapshotIo`]: the reader failed.
    pub fn read_snapshot(r: &mut impl Read) -> Result<ReplayBuffer, ReplayError> {
        let mut magic = [0_u8; 8];
        let n = read_full(r, &mut magic).map_err(io_error("reading", "magic"))?;
        if magic[..n] != MAGIC[..n] {
            return Err(ReplayError::NotASnapshot {
                found: magic[..n].escape_ascii().to_string(),
            });
        }
        if n < MAGIC.len() {
            return Err(ReplayError::SnapshotTruncated {
                section: "magic",
                expected: MAGIC.len() as u64,
                got: n as u64,
            });
        }

        let h = Header::read(r)?;
        h.check()?;
        let mut scratch = Vec::new();
        let episodes = read_episodes(r, &h, &mut scratch)?;

        let (d, f) = (h.dims, h.filled_rows);
        let cap = h.config.capacity;
        let obs_len = h.full_len("observation", d.obs_dim)?;
        let goal_len = h.full_len("achieved_goal", d.goal_dim)?;
        let action_len = h.full_len("action", d.action_dim)?;
        // f ≤ cap, so these counts do not overflow.
        let s = &mut scratch;
        let observation = read_array(r, "observation", f * d.obs_dim, obs_len, s)?;
        let achieved_goal = read_array(r, "achieved_goal", f * d.goal_dim, goal_len, s)?;
        let desired_goal = read_array(r, "desired_goal", f * d.goal_dim, goal_len, s)?;
        let action = read_array(r, "action", f * d.action_dim, action_len, s)?;
        let reward = read_array(r, "reward", f, cap, s)?;
        let terminated: Vec<u8> = read_array(r, "terminated", f, cap, s)?;
        let remaining: Vec<u32> = read_array(r, "remaining", f, cap, s)?;
        drop(scratch);

        check_finite("observation", &observation[..f * d.obs_dim], d.obs_dim)?;
        check_finite(
            "achieved_goal",
            &achieved_goal[..f * d.goal_dim],
            d.goal_dim,
        )?;
        check_finite("desired_goal", &desired_goal[..f * d.goal_dim], d.goal_dim)?;
        check_finite("action", &action[..f * d.action_dim], d.action_dim)?;
        check_finite("reward", &reward[..f], 1)?;
        if let Some(row) = terminated[..f].iter().position(|&t| t > 1) {
            return Err(inconsistent(format!(
                "`terminated` of row {row} is {}, not 0 or 1",
                terminated[row]
            )));
        }
        // Exactly the non-final rows of held episodes are sampleable, each with the number of
        // steps left in its episode: sampling relies on it to find successors and final rows.
        for slot in &episodes {
            for i in 0..slot.rows {
                let row = (slot.start + i) % cap;
                if row >= f {
                    return Err(inconsistent(format!(
                        "an episode occupies row {row}, beyond the {f} filled rows"
                    )));
                }
                let expected = (slot.rows - 1 - i) as u64;
                if u64::from(remaining[row]) != expected {
                    return Err(inconsistent(format!(
                        "row {row} has {} steps remaining, its episode says {expected}",
                        remaining[row]
                    )));
                }
            }
        }
        let sampleable = remaining[..f].iter().filter(|&&n| n > 0).count();
        if sampleable != h.transitions {
            return Err(inconsistent(format!(
                "{sampleable} rows are marked sampleable, but the episodes hold {} transitions",
                h.transitions
            )));
        }

        let mut rng = ChaCha8Rng::from_seed(h.rng_seed);
        rng.set_stream(h.rng_stream);
        rng.set_word_pos(h.rng_word_pos);
        Ok(ReplayBuffer {
            config: h.config,
            dims: d,
            capacity: cap,
            observation,
            achieved_goal,
            desired_goal,
            action,
            reward,
            terminated,
            remaining,
            episodes,
            write: h.write,
            used_rows: h.used_rows,
            filled_rows: f,
            transitions: h.transitions,
            episodes_inserted: h.episodes_inserted,
            transitions_inserted: h.transitions_inserted,
            rng,
        })
    }
}

/// The counters of a [`SampleToInsertRatio`], to checkpoint next to a replay snapshot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RateLimiterCounters {
    /// Transitions inserted so far.
    pub inserts: u64,
    /// Transitions sampled so far.
    pub samples: u64,
}

impl SampleToInsertRatio {
    /// The limiter's counters, for a checkpoint.
    pub fn counters(&self) -> RateLimiterCounters {
        RateLimiterCounters {
            inserts: self.inserts(),
            samples: self.samples(),
        }
    }

    /// A limiter that continues from checkpointed `counters`: it makes the same
    /// `can_insert` / `can_sample` decisions as the limiter they were taken from (when given
    /// the same config).
    ///
    /// # Errors
    /// [`ReplayError::InvalidConfig`] when `config` is out of range, as [`Self::new`].
    pub fn restore(
        config: RateLimiterConfig,
        counters: RateLimiterCounters,
    ) -> Result<Self, ReplayError> {
        let mut limiter = Self::new(config)?;
        limiter.record_insert(counters.inserts);
        limiter.record_sample(counters.samples);
        Ok(limiter)
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeSet;
    use std::time::Instant;

    use garla_types::{Episode, GoalReward, Transition};

    use super::*;
    use crate::Batch;

    /// A 2-D goal, met within 0.15 in x and 0.05 in y.
    struct Plane;

    impl GoalReward for Plane {
        fn compute_reward(&self, achieved: &[f32], desired: &[f32]) -> f32 {
            let met =
                (achieved[0] - desired[0]).abs() < 0.15 && (achieved[1] - desired[1]).abs() < 0.05;
            if met { 1.0 } else { 0.0 }
        }
        fn goal_dim(&self) -> usize {
            2
        }
    }

    const DIMS: ReplayDims = ReplayDims {
        obs_dim: 3,
        goal_dim: 2,
        action_dim: 2,
    };

    /// Stored desired goals have x = 9, which no achieved goal reaches: a sampled goal with
    /// x < 9 is a relabeled one.
    const DESIRED_X: f32 = 9.0;

    /// Byte offsets of header fields (after the 8-byte magic).
    const OFF_CAPACITY: usize = 8;
    const OFF_HER: usize = 16;
    const OFF_OBS_DIM: usize = 29;
    const OFF_WRITE: usize = 53;
    const OFF_FILLED: usize = 69;
    const OFF_TRANSITIONS: usize = 77;
    const OFF_NUM_EPISODES: usize = 101;
    const OFF_WORD_POS: usize = 149;
    const HEADER_END: usize = 165;

    const SECTIONS: [&str; 10] = [
        "magic",
        "header",
        "episodes",
        "observation",
        "achieved_goal",
        "desired_goal",
        "action",
        "reward",
        "terminated",
        "remaining",
    ];

    const STRATEGIES: [GoalStrategy; 3] = [
        GoalStrategy::Final,
        GoalStrategy::Future { k: 4 },
        GoalStrategy::None,
    ];

    /// Episode `id` of `steps` steps with distinct values everywhere.
    fn episode(id: u32, steps: usize) -> Episode {
        let idf = id as f32;
        let obs = |t: usize| vec![idf, t as f32, (idf * 0.37 + t as f32).sin()];
        let achieved = |t: usize| vec![t as f32 * 0.1, idf * 0.01];
        let terminates = id.is_multiple_of(3);
        Episode {
            transitions: (0..steps)
                .map(|t| Transition {
                    observation: obs(t),
                    achieved_goal: achieved(t),
                    desired_goal: vec![DESIRED_X, idf * 0.01],
                    action: vec![(t as f32).cos(), -0.5 * idf],
                    reward: -0.25 * t as f32,
                    next_observation: obs(t + 1),
                    next_achieved_goal: achieved(t + 1),
                    terminated: terminates && t + 1 == steps,
                    truncated: !terminates && t + 1 == steps,
                    policy_version: u64::from(id),
                })
                .collect(),
        }
    }

    fn steps_of(id: u32) -> usize {
        2 + (id as usize * 7) % 5
    }

    fn buffer(capacity: usize, her: GoalStrategy) -> ReplayBuffer {
        ReplayBuffer::new(
            ReplayConfig {
                capacity,
                her,
                seed: 11,
            },
            DIMS,
        )
        .expect("valid config")
    }

    /// A 23-row buffer after 20 episodes of 3 to 7 rows (≈100 rows: it wrapped and evicted
    /// several times), sampled in between so the RNG sits mid-block.
    fn wrapped(her: GoalStrategy) -> ReplayBuffer {
        let mut buf = buffer(23, her);
        for id in 0..20 {
            buf.insert_episode(&episode(id, steps_of(id)))
                .expect("valid episode");
            if id % 3 == 2 {
                buf.sample(3, &Plane).expect("enough transitions");
            }
        }
        assert_eq!(buf.filled_rows, buf.capacity, "the ring wrapped");
        assert!(buf.episodes_inserted() > buf.num_episodes() as u64 + 5);
        assert_ne!(buf.write, 0);
        buf
    }

    fn snapshot(buf: &ReplayBuffer) -> Vec<u8> {
        let mut bytes = Vec::new();
        buf.write_snapshot(&mut bytes).expect("a Vec does not fail");
        bytes
    }

    fn restore(bytes: &[u8]) -> ReplayBuffer {
        ReplayBuffer::read_snapshot(&mut &bytes[..]).expect("a complete snapshot")
    }

    fn bits(values: &[f32]) -> Vec<u32> {
        values.iter().map(|v| v.to_bits()).collect()
    }

    fn batch_bits(b: &Batch) -> Vec<u32> {
        let mut out = vec![b.size as u32, b.obs_width as u32, b.action_width as u32];
        for part in [&b.obs, &b.action, &b.reward, &b.next_obs, &b.terminated] {
            out.extend(bits(part));
        }
        out
    }

    /// Every field, arrays bit for bit (over the full capacity), and the RNG state.
    fn assert_same_state(a: &ReplayBuffer, b: &ReplayBuffer) {
        assert_eq!(a.config, b.config);
        assert_eq!(a.dims, b.dims);
        assert_eq!(a.capacity, b.capacity);
        assert_eq!(bits(&a.observation), bits(&b.observation), "observation");
        assert_eq!(
            bits(&a.achieved_goal),
            bits(&b.achieved_goal),
            "achieved_goal"
        );
        assert_eq!(bits(&a.desired_goal), bits(&b.desired_goal), "desired_goal");
        assert_eq!(bits(&a.action), bits(&b.action), "action");
        assert_eq!(bits(&a.reward), bits(&b.reward), "reward");
        assert_eq!(a.terminated, b.terminated, "terminated");
        assert_eq!(a.remaining, b.remaining, "remaining");
        assert_eq!(a.episodes, b.episodes, "episode index");
        assert_eq!(
            (a.write, a.used_rows, a.filled_rows, a.transitions),
            (b.write, b.used_rows, b.filled_rows, b.transitions),
            "ring positions"
        );
        assert_eq!(a.len(), b.len());
        assert_eq!(a.num_episodes(), b.num_episodes());
        assert_eq!(a.episodes_inserted(), b.episodes_inserted());
        assert_eq!(a.transitions_inserted(), b.transitions_inserted());
        assert!(a.rng == b.rng, "RNG state");
        assert_eq!(a.rng.get_word_pos(), b.rng.get_word_pos());
        assert_eq!(
            a.memory_bytes(),
            b.memory_bytes(),
            "full capacity allocated"
        );
    }

    /// Samples `sizes` from both and checks the batches are bit-identical; returns how many
    /// sampled transitions had a relabeled goal.
    fn assert_same_samples(a: &mut ReplayBuffer, b: &mut ReplayBuffer, sizes: &[usize]) -> usize {
        let mut relabeled = 0;
        for (i, &n) in sizes.iter().enumerate() {
            let x = a.sample(n, &Plane).expect("enough transitions");
            let y = b.sample(n, &Plane).expect("enough transitions");
            assert_eq!(batch_bits(&x), batch_bits(&y), "sample {i} of {n}");
            relabeled += (0..n).filter(|r| x.obs[r * 5 + 3] < DESIRED_X).count();
        }
        relabeled
    }

    fn patched(bytes: &[u8], offset: usize, value: &[u8]) -> ReplayError {
        let mut b = bytes.to_vec();
        b[offset..offset + value.len()].copy_from_slice(value);
        ReplayBuffer::read_snapshot(&mut b.as_slice()).expect_err("a corrupt snapshot")
    }

    fn assert_inconsistent(err: &ReplayError, needle: &str) {
        let ReplayError::SnapshotInconsistent { problem } = err else {
            panic!("expected an inconsistent snapshot, got {err:?}");
        };
        assert!(problem.contains(needle), "`{needle}` not in: {problem}");
        assert!(err.to_string().contains("replay snapshot is inconsistent"));
    }

    #[test]
    fn round_trip_after_wrap_around_restores_every_field() {
        for her in STRATEGIES {
            let buf = wrapped(her);
            let restored = restore(&snapshot(&buf));
            assert_same_state(&buf, &restored);
            assert_eq!(restored.len(), buf.len());
            assert_eq!(restored.num_episodes(), buf.num_episodes());
            assert_eq!(restored.episodes_inserted(), 20);
            assert_eq!(
                restored.transitions_inserted(),
                (0..20).map(|id| steps_of(id) as u64).sum::<u64>()
            );
        }
    }

    #[test]
    fn restored_buffer_samples_identical_batches() {
        for her in STRATEGIES {
            let mut original = wrapped(her);
            let mut restored = restore(&snapshot(&original));
            let relabeled =
                assert_same_samples(&mut original, &mut restored, &[5, 8, 1, 8, 3, 8, 8]);
            if her == GoalStrategy::None {
                assert_eq!(relabeled, 0);
            } else {
                assert!(relabeled > 5, "{her:?}: only {relabeled} relabeled");
            }
            assert_same_state(&original, &restored);
        }
    }

    #[test]
    fn restored_buffer_accepts_inserts_identically() {
        for her in [GoalStrategy::Final, GoalStrategy::Future { k: 2 }] {
            let mut original = wrapped(her);
            let mut restored = restore(&snapshot(&original));
            for id in 100..106 {
                let ep = episode(id, 2 + id as usize % 5);
                let a = original.insert_episode(&ep).expect("valid");
                let b = restored.insert_episode(&ep).expect("valid");
                assert_eq!(a, b, "episode index");
                assert_same_state(&original, &restored);
                assert_same_samples(&mut original, &mut restored, &[4, 7]);
            }
            // A snapshot of the restored buffer is byte-identical to the original's.
            assert_eq!(snapshot(&original), snapshot(&restored));
        }
    }

    #[test]
    fn partly_filled_and_empty_buffers_round_trip() {
        let mut buf = buffer(50, GoalStrategy::Future { k: 4 });
        buf.insert_episode(&episode(1, 4)).expect("valid");
        buf.insert_episode(&episode(2, 6)).expect("valid");
        buf.sample(2, &Plane).expect("enough");
        let bytes = snapshot(&buf);
        // Only the 12 filled rows are stored: 4 × (3 + 2 + 2 + 2 + 1) + 1 + 4 bytes each.
        assert_eq!(bytes.len(), HEADER_END + 16 * 2 + 12 * 45);
        let mut restored = restore(&bytes);
        assert_same_state(&buf, &restored);
        assert_eq!(
            restored.memory_bytes(),
            buffer(50, GoalStrategy::Final).memory_bytes()
        );
        assert_same_samples(&mut buf, &mut restored, &[6, 10, 1]);

        let mut empty = buffer(50, GoalStrategy::Final);
        let bytes = snapshot(&empty);
        assert_eq!(bytes.len(), HEADER_END);
        let mut restored = restore(&bytes);
        assert_same_state(&empty, &restored);
        assert!(restored.is_empty());
        assert_eq!(
            restored.sample(1, &Plane).expect_err("empty"),
            empty.sample(1, &Plane).expect_err("empty")
        );
        for id in 0..3 {
            let ep = episode(id, 5);
            assert_eq!(empty.insert_episode(&ep), restored.insert_episode(&ep));
        }
        assert_same_samples(&mut empty, &mut restored, &[3, 9]);
        assert_same_state(&empty, &restored);
    }

    #[test]
    fn garbage_is_not_a_snapshot() {
        let garbage: [&[u8]; 6] = [
            b"hello, world: this is not a replay snapshot",
            b"{\"capacity\": 10}",
            &[0xff; 64],
            b"GARLARB2 a later format version",
            b"GARLARZ",
            b"\x00",
        ];
        for bytes in garbage {
            let err = ReplayBuffer::read_snapshot(&mut &bytes[..]).expect_err("garbage");
            let ReplayError::NotASnapshot { found } = &err else {
                panic!("{bytes:?}: expected NotASnapshot, got {err:?}");
            };
            assert!(!found.is_empty());
            let message = err.to_string();
            assert!(message.contains("not a replay snapshot"), "{message}");
            assert!(message.contains("write_snapshot"), "{message}");
        }
        let err = ReplayBuffer::read_snapshot(&mut &b"hello, world"[..]).expect_err("garbage");
        assert!(err.to_string().contains("\"hello, w\""), "{err}");
    }

    #[test]
    fn every_truncation_is_an_error_naming_the_section() {
        let buf = wrapped(GoalStrategy::Future { k: 4 });
        let bytes = snapshot(&buf);
        let mut seen = BTreeSet::new();
        for cut in 0..bytes.len() {
            match ReplayBuffer::read_snapshot(&mut &bytes[..cut]) {
                Err(ReplayError::SnapshotTruncated {
                    section,
                    expected,
                    got,
                }) => {
                    assert!(got < expected, "cut {cut}: {got} of {expected}");
                    seen.insert(section);
                }
                other => panic!("cut at {cut} of {}: {other:?}", bytes.len()),
            }
        }
        assert_eq!(seen, SECTIONS.into_iter().collect::<BTreeSet<_>>());
        assert!(ReplayBuffer::read_snapshot(&mut bytes.as_slice()).is_ok());

        // Cut 10 bytes into `observation`: it should hold 23 rows × 3 × 4 bytes.
        let obs_start = HEADER_END + 16 * buf.num_episodes();
        let err = ReplayBuffer::read_snapshot(&mut &bytes[..obs_start + 10]).expect_err("cut");
        assert_eq!(
            err,
            ReplayError::SnapshotTruncated {
                section: "observation",
                expected: 23 * 3 * 4,
                got: 10,
            }
        );
        let message = err.to_string();
        assert!(
            message.contains("truncated in section `observation`"),
            "{message}"
        );
        assert!(message.contains("expected 276 bytes, got 10"), "{message}");
        let err = ReplayBuffer::read_snapshot(&mut &bytes[..20]).expect_err("cut");
        assert_eq!(
            err,
            ReplayError::SnapshotTruncated {
                section: "header",
                expected: 157,
                got: 12,
            }
        );
        let err = ReplayBuffer::read_snapshot(&mut &bytes[..0]).expect_err("empty");
        assert_eq!(
            err,
            ReplayError::SnapshotTruncated {
                section: "magic",
                expected: 8,
                got: 0,
            }
        );
    }

    #[test]
    fn inconsistent_snapshots_are_refused() {
        let buf = wrapped(GoalStrategy::Final);
        let bytes = snapshot(&buf);
        let n = buf.num_episodes();
        let cap = buf.capacity();
        let obs_start = HEADER_END + 16 * n;
        let remaining_start = bytes.len() - 4 * cap;
        let terminated_start = remaining_start - cap;

        assert_inconsistent(
            &patched(&bytes, OFF_CAPACITY, &1_u64.to_le_bytes()),
            "capacity",
        );
        assert_inconsistent(&patched(&bytes, OFF_HER, &[7]), "HER strategy");
        assert_inconsistent(
            &patched(&bytes, OFF_FILLED, &(cap as u64 + 1).to_le_bytes()),
            "filled rows exceed",
        );
        let write = (buf.write as u64 + 1) % cap as u64;
        assert_inconsistent(
            &patched(&bytes, OFF_WRITE, &write.to_le_bytes()),
            "write row",
        );
        assert_inconsistent(
            &patched(
                &bytes,
                OFF_TRANSITIONS,
                &(buf.len() as u64 + 1).to_le_bytes(),
            ),
            "transitions held",
        );
        // A huge episode count is refused before anything is allocated for it.
        assert_inconsistent(
            &patched(&bytes, OFF_NUM_EPISODES, &u64::MAX.to_le_bytes()),
            "episodes cannot fit",
        );
        assert_inconsistent(
            &patched(&bytes, OFF_WORD_POS, &u128::MAX.to_le_bytes()),
            "RNG word position",
        );
        assert_inconsistent(
            &patched(&bytes, OFF_OBS_DIM, &(u64::MAX / 2).to_le_bytes()),
            "overflows",
        );
        // Representable but unallocatable: refused cleanly instead of aborting.
        let err = patched(&bytes, OFF_OBS_DIM, &(1_u64 << 59).to_le_bytes());
        assert!(
            matches!(
                err,
                ReplayError::SnapshotTooLarge {
                    section: "observation",
                    ..
                }
            ),
            "{err:?}"
        );
        assert!(err.to_string().contains("allocation failed"), "{err}");
        // The oldest episode's start moved: the episodes no longer tile the ring.
        let start = buf.episodes[0].start as u64;
        assert_inconsistent(
            &patched(
                &bytes,
                HEADER_END,
                &((start + 1) % cap as u64).to_le_bytes(),
            ),
            "episode",
        );
        // A final row (remaining 0) marked as sampleable.
        let final_row = (buf.write + cap - 1) % cap;
        assert_eq!(buf.remaining[final_row], 0);
        assert_inconsistent(
            &patched(
                &bytes,
                remaining_start + 4 * final_row,
                &3_u32.to_le_bytes(),
            ),
            "steps remaining",
        );
        assert_inconsistent(&patched(&bytes, terminated_start, &[2]), "terminated");
        assert_inconsistent(
            &patched(&bytes, obs_start + 4, &f32::NAN.to_le_bytes()),
            "`observation` of row 0",
        );
    }

    #[test]
    fn io_errors_name_the_section_and_keep_the_io_error_as_source() {
        /// Accepts `left` bytes, then reports a full disk.
        struct FullDisk {
            left: usize,
        }
        impl Write for FullDisk {
            fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
                if self.left == 0 {
                    return Err(std::io::Error::new(ErrorKind::StorageFull, "disk full"));
                }
                let n = buf.len().min(self.left);
                self.left -= n;
                Ok(n)
            }
            fn flush(&mut self) -> std::io::Result<()> {
                Ok(())
            }
        }
        let buf = wrapped(GoalStrategy::Final);
        let err = buf
            .write_snapshot(&mut FullDisk {
                left: HEADER_END + 10,
            })
            .expect_err("the disk fills up");
        let ReplayError::SnapshotIo {
            action,
            section,
            source,
        } = &err
        else {
            panic!("expected an I/O error, got {err:?}");
        };
        assert_eq!((*action, *section), ("writing", "episodes"));
        assert_eq!(source.get().kind(), ErrorKind::StorageFull);
        let message = err.to_string();
        assert!(message.contains("section `episodes`"), "{message}");
        assert!(message.contains("disk full"), "{message}");
        let source = std::error::Error::source(&err).expect("the I/O error is the source");
        assert_eq!(source.to_string(), "disk full");
        assert_eq!(err.clone(), err);

        struct Broken;
        impl Read for Broken {
            fn read(&mut self, _: &mut [u8]) -> std::io::Result<usize> {
                Err(std::io::Error::new(ErrorKind::PermissionDenied, "no"))
            }
        }
        let err = ReplayBuffer::read_snapshot(&mut Broken).expect_err("unreadable");
        assert!(
            matches!(
                &err,
                ReplayError::SnapshotIo {
                    action: "reading",
                    section: "magic",
                    ..
                }
            ),
            "{err:?}"
        );
    }

    #[test]
    fn slow_interrupted_readers_restore_the_same_buffer_and_leave_what_follows() {
        /// Hands out 1 to 7 bytes per call and is interrupted every third call.
        struct Trickle<'a> {
            data: &'a [u8],
            calls: usize,
        }
        impl Read for Trickle<'_> {
            fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
                self.calls += 1;
                if self.calls.is_multiple_of(3) {
                    return Err(ErrorKind::Interrupted.into());
                }
                let n = buf.len().min(self.calls % 7 + 1).min(self.data.len());
                buf[..n].copy_from_slice(&self.data[..n]);
                self.data = &self.data[n..];
                Ok(n)
            }
        }
        let buf = wrapped(GoalStrategy::Future { k: 4 });
        let mut bytes = snapshot(&buf);
        bytes.extend_from_slice(b"next record");
        let mut reader = Trickle {
            data: &bytes,
            calls: 0,
        };
        let restored = ReplayBuffer::read_snapshot(&mut reader).expect("complete");
        assert_same_state(&buf, &restored);
        assert_eq!(reader.data, b"next record");
    }

    #[test]
    fn rate_limiter_counters_round_trip_and_restore_the_same_decisions() {
        let config = RateLimiterConfig {
            samples_per_insert: 8.0,
            min_size_to_sample: 100,
            error_buffer: 64.0,
        };
        let drive = |limiter: &mut SampleToInsertRatio, ticks: u64| {
            for tick in 0..ticks {
                let n = 1 + tick % 4;
                if limiter.can_insert(n) {
                    limiter.record_insert(n);
                }
                if tick.is_multiple_of(2) && limiter.can_sample(16) {
                    limiter.record_sample(16);
                }
            }
        };
        let mut limiter = SampleToInsertRatio::new(config.clone()).expect("valid");
        drive(&mut limiter, 301);
        let counters = limiter.counters();
        assert_eq!(
            counters,
            RateLimiterCounters {
                inserts: limiter.inserts(),
                samples: limiter.samples(),
            }
        );
        assert!(counters.inserts > 100 && counters.samples > 0);

        let json = serde_json::to_string(&counters).expect("serializable");
        assert_eq!(
            json,
            format!(
                "{{\"inserts\":{},\"samples\":{}}}",
                counters.inserts, counters.samples
            )
        );
        let back: RateLimiterCounters = serde_json::from_str(&json).expect("deserializable");
        assert_eq!(back, counters);

        let mut restored = SampleToInsertRatio::restore(config.clone(), back).expect("valid");
        assert_eq!(restored, limiter);
        let ns = [0, 1, 3, 4, 16, 64, 256, 4096];
        let decisions = |l: &SampleToInsertRatio| -> Vec<(bool, bool)> {
            ns.iter()
                .map(|&n| (l.can_insert(n), l.can_sample(n)))
                .collect()
        };
        let d = decisions(&limiter);
        assert_eq!(decisions(&restored), d);
        assert!(d.iter().any(|p| p.0) && d.iter().any(|p| !p.0), "{d:?}");
        assert!(d.iter().any(|p| p.1) && d.iter().any(|p| !p.1), "{d:?}");
        drive(&mut limiter, 200);
        drive(&mut restored, 200);
        assert_eq!(restored, limiter);

        assert_eq!(
            SampleToInsertRatio::restore(config.clone(), RateLimiterCounters::default()),
            SampleToInsertRatio::new(config.clone())
        );
        let err = SampleToInsertRatio::restore(
            RateLimiterConfig {
                samples_per_insert: -1.0,
                ..config
            },
            counters,
        )
        .expect_err("invalid config");
        assert!(err.to_string().contains("samples_per_insert"), "{err}");
        assert!(serde_json::from_str::<RateLimiterCounters>("{\"inserts\":1}").is_err());
    }

    /// Episode `id` of the door task: observation 34, goal 2, action 6.
    fn door_episode(id: usize, steps: usize) -> Episode {
        let obs = |t: usize| -> Vec<f32> { (0..34).map(|i| (id * 1000 + t + i) as f32).collect() };
        let goal = |t: usize| vec![t as f32 * 0.01, 0.0];
        Episode {
            transitions: (0..steps)
                .map(|t| Transition {
                    observation: obs(t),
                    achieved_goal: goal(t),
                    desired_goal: vec![1.57, 0.5],
                    action: vec![0.1; 6],
                    reward: 0.0,
                    next_observation: obs(t + 1),
                    next_achieved_goal: goal(t + 1),
                    terminated: false,
                    truncated: t + 1 == steps,
                    policy_version: 0,
                })
                .collect(),
        }
    }

    /// A 2-D door goal (hinge angle, handle), met within 0.1 on both.
    struct Door;

    impl GoalReward for Door {
        fn compute_reward(&self, achieved: &[f32], desired: &[f32]) -> f32 {
            let met = achieved
                .iter()
                .zip(desired)
                .all(|(a, d)| (a - d).abs() < 0.1);
            if met { 1.0 } else { 0.0 }
        }
        fn goal_dim(&self) -> usize {
            2
        }
    }

    #[test]
    #[ignore = "benchmark: writes and reads a ~187 MB snapshot in the temporary directory"]
    fn snapshot_of_a_million_door_transitions() {
        let door = ReplayDims {
            obs_dim: 34,
            goal_dim: 2,
            action_dim: 6,
        };
        let config = ReplayConfig {
            capacity: 1_010_000,
            her: GoalStrategy::Future { k: 4 },
            seed: 3,
        };
        let mut buf = ReplayBuffer::new(config, door).expect("valid config");
        for id in 0..10_000 {
            buf.insert_episode(&door_episode(id, 100))
                .expect("valid episode");
        }
        assert_eq!(buf.len(), 1_000_000);
        buf.sample(256, &Door).expect("enough");

        let path = std::env::temp_dir().join(format!(
            "garla-replay-snapshot-bench-{}.bin",
            std::process::id()
        ));
        let start = Instant::now();
        let mut file = std::fs::File::create(&path).expect("temporary file");
        buf.write_snapshot(&mut file).expect("written");
        let write = start.elapsed();
        file.sync_all().expect("synced");
        let write_synced = start.elapsed();
        drop(file);
        let size = std::fs::metadata(&path).expect("written file").len();

        let start = Instant::now();
        let mut file = std::fs::File::open(&path).expect("written file");
        let mut restored = ReplayBuffer::read_snapshot(&mut file).expect("complete");
        let read = start.elapsed();
        drop(file);
        std::fs::remove_file(&path).expect("removable");

        println!(
            "snapshot of {} door transitions ({} rows, {} episodes): {} bytes ({:.1} MB); \
             write {:.3} s ({:.3} s with sync_all), read {:.3} s (from the page cache), \
             write + read {:.3} s",
            buf.len(),
            buf.filled_rows,
            buf.num_episodes(),
            size,
            size as f64 / 1e6,
            write.as_secs_f64(),
            write_synced.as_secs_f64(),
            read.as_secs_f64(),
            (write + read).as_secs_f64()
        );
        assert_eq!(size, 165 + 16 * 10_000 + 1_010_000 * 185);
        assert_same_state(&buf, &restored);
        for _ in 0..3 {
            let a = buf.sample(256, &Door).expect("enough");
            let b = restored.sample(256, &Door).expect("enough");
            assert_eq!(batch_bits(&a), batch_bits(&b));
        }
    }
}
