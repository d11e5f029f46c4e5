//! Snapshots that must be refused: garbage, truncations, inconsistent headers, snapshots of
//! another buffer and I/O errors, each naming what is wrong (the round trips are in the
//! parent module, with the helpers both use).

use super::*;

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
fn a_snapshot_of_another_buffer_is_refused_before_its_arrays_are_allocated() {
    let her = GoalStrategy::Future { k: 4 };
    let buf = wrapped(her);
    let bytes = snapshot(&buf);
    let config = buf.config().clone();
    let same = ReplayBuffer::read_snapshot_for(&mut &bytes[..], &config, DIMS)
        .expect("the snapshot's own config and dims");
    assert_same_state(&buf, &same);
    // The sampling seed is not compared: the restored buffer continues its own stream.
    let reseeded = ReplayConfig {
        seed: 12,
        ..config.clone()
    };
    assert!(ReplayBuffer::read_snapshot_for(&mut &bytes[..], &reseeded, DIMS).is_ok());
    let refused = |bytes: &[u8], config: &ReplayConfig, dims| match ReplayBuffer::read_snapshot_for(
        &mut &bytes[..],
        config,
        dims,
    )
    .err()
    {
        Some(ReplayError::SnapshotMismatch {
            what,
            snapshot,
            expected,
        }) => format!("{what}: {snapshot} / {expected}"),
        other => panic!("not refused as a mismatch: {other:?}"),
    };
    let bigger = ReplayConfig {
        capacity: 24,
        ..config.clone()
    };
    assert_eq!(
        refused(&bytes, &bigger, DIMS),
        "capacity: 23 rows / 24 rows"
    );
    let final_goal = ReplayConfig {
        her: GoalStrategy::Final,
        ..config.clone()
    };
    assert_eq!(
        refused(&bytes, &final_goal, DIMS),
        "HER strategy: Future { k: 4 } / Final"
    );
    let wider = ReplayDims { obs_dim: 4, ..DIMS };
    assert!(refused(&bytes, &config, wider).starts_with("dimensions: ReplayDims { obs_dim: 3"));
    // A header that claims 2^40 rows (13 TB of observations) is refused by the run's config
    // from its header alone.
    let mut huge = snapshot(&buffer(23, her));
    huge[OFF_CAPACITY..OFF_CAPACITY + 8].copy_from_slice(&(1_u64 << 40).to_le_bytes());
    assert_eq!(
        refused(&huge, &config, DIMS),
        "capacity: 1099511627776 rows / 23 rows"
    );
    let message = ReplayBuffer::read_snapshot_for(&mut &huge[..], &config, DIMS)
        .expect_err("refused")
        .to_string();
    assert!(message.contains("config.toml"), "{message}");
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
