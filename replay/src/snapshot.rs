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

/// Returns [`ReplayError::SnapshotInconsistent`] with the `format!`ted problem unless `$ok`.
macro_rules! ensure {
    ($ok:expr, $($problem:tt)+) => {
        if !$ok {
            return Err(inconsistent(format!($($problem)+)));
        }
    };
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
    /// Refuses a header of another buffer than `config` and `dims` describe.
    fn check_matches(&self, config: &ReplayConfig, dims: ReplayDims) -> Result<(), ReplayError> {
        let mismatch = |what, snapshot: String, expected: String| {
            Err(ReplayError::SnapshotMismatch {
                what,
                snapshot,
                expected,
            })
        };
        if self.config.capacity != config.capacity {
            let (s, e) = (self.config.capacity, config.capacity);
            return mismatch("capacity", format!("{s} rows"), format!("{e} rows"));
        }
        if self.config.her != config.her {
            let (s, e) = (self.config.her, config.her);
            return mismatch("HER strategy", format!("{s:?}"), format!("{e:?}"));
        }
        if self.dims != dims {
            return mismatch(
                "dimensions",
                format!("{:?}", self.dims),
                format!("{dims:?}"),
            );
        }
        Ok(())
    }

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
        // Fields are evaluated in the order written: the order of the bytes, and the HER code
        // is checked only once the whole section has been read.
        Ok(Self {
            dims: ReplayDims {
                obs_dim: h.usize("the observation length")?,
                goal_dim: h.usize("the goal length")?,
                action_dim: h.usize("the action length")?,
            },
            write: h.usize("the write row")?,
            used_rows: h.usize("the used row count")?,
            filled_rows: h.usize("the filled row count")?,
            transitions: h.usize("the transition count")?,
            episodes_inserted: h.u64()?,
            transitions_inserted: h.u64()?,
            num_episodes: h.usize("the episode count")?,
            rng_seed: h.bytes()?,
            rng_stream: h.u64()?,
            rng_word_pos: u128::from_le_bytes(h.bytes()?),
            config: ReplayConfig {
                capacity,
                her: decode_her(tag, k)?,
                seed,
            },
        })
    }

    /// Checks that the header's numbers agree with each other.
    fn check(&self) -> Result<(), ReplayError> {
        self.config
            .validate()
            .map_err(|e| inconsistent(format!("its config is invalid ({e})")))?;
        let cap = self.config.capacity;
        let (write, used, filled) = (self.write, self.used_rows, self.filled_rows);
        let (episodes, transitions) = (self.num_episodes, self.transitions);
        ensure!(
            filled <= cap,
            "{filled} filled rows exceed the capacity of {cap} rows"
        );
        ensure!(
            write < cap,
            "the write row {write} is outside the capacity of {cap} rows"
        );
        ensure!(
            filled == cap || write == filled,
            "the ring has not wrapped yet ({filled} of {cap} rows filled) but its write row is \
             {write} instead of {filled}"
        );
        ensure!(
            used <= filled,
            "{used} used rows exceed the {filled} filled rows"
        );
        ensure!(
            episodes <= used / 2,
            "{episodes} episodes cannot fit in {used} used rows (an episode takes at least 2)"
        );
        ensure!(
            transitions == used - episodes,
            "{transitions} transitions held, but {episodes} episodes in {used} rows hold {}",
            used - episodes
        );
        let (episodes_inserted, transitions_inserted) =
            (self.episodes_inserted, self.transitions_inserted);
        ensure!(
            episodes_inserted >= episodes as u64,
            "{episodes} episodes held but only {episodes_inserted} ever inserted"
        );
        ensure!(
            transitions_inserted >= transitions as u64,
            "{transitions} transitions held but only {transitions_inserted} ever inserted"
        );
        ensure!(
            self.rng_word_pos < WORD_POS_LIMIT,
            "the RNG word position {} exceeds ChaCha's 2^68",
            self.rng_word_pos
        );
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
        ensure!(
            start < cap as u64 && (2..=cap as u64).contains(&rows),
            "episode {i} (oldest first) of {rows} rows from row {start} does not fit the \
             capacity of {cap} rows"
        );
        let (start, rows) = (start as usize, rows as usize);
        if let Some(expected) = next_start {
            ensure!(
                start == expected,
                "episode {i} (oldest first) starts at row {start}, but the one before it ends \
                 at row {expected}"
            );
        }
        next_start = Some((start + rows) % cap);
        rows_sum += rows as u64;
        slots.push_back(EpisodeSlot { start, rows });
    }
    ensure!(
        rows_sum == h.used_rows as u64,
        "the episodes take {rows_sum} rows, the header says {} are used",
        h.used_rows
    );
    if let Some(end) = next_start {
        ensure!(
            end == h.write,
            "the newest episode ends at row {end}, but the write row is {}",
            h.write
        );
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
        Self::read_snapshot_checked(r, None)
    }

    /// [`ReplayBuffer::read_snapshot`] for a run resuming with `config` and `dims`: a snapshot
    /// of another capacity, HER strategy or dimensions is refused
    /// ([`ReplayError::SnapshotMismatch`]) as soon as its header is read, before anything is
    /// allocated. The sampling seed is not compared: a restored buffer continues its own
    /// random stream.
    pub fn read_snapshot_for(
        r: &mut impl Read,
        config: &ReplayConfig,
        dims: ReplayDims,
    ) -> Result<ReplayBuffer, ReplayError> {
        Self::read_snapshot_checked(r, Some((config, dims)))
    }

    fn read_snapshot_checked(
        r: &mut impl Read,
        expected: Option<(&ReplayConfig, ReplayDims)>,
    ) -> Result<ReplayBuffer, ReplayError> {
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
        if let Some((config, dims)) = expected {
            h.check_matches(config, dims)?;
        }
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
                ensure!(
                    row < f,
                    "an episode occupies row {row}, beyond the {f} filled rows"
                );
                let expected = (slot.rows - 1 - i) as u64;
                ensure!(
                    u64::from(remaining[row]) == expected,
                    "row {row} has {} steps remaining, its episode says {expected}",
                    remaining[row]
                );
            }
        }
        let sampleable = remaining[..f].iter().filter(|&&n| n > 0).count();
        ensure!(
            sampleable == h.transitions,
            "{sampleable} rows are marked sampleable, but the episodes hold {} transitions",
            h.transitions
        );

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
#[path = "snapshot_tests.rs"]
mod tests;
