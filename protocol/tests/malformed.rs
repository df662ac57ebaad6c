//! Malformed input always returns an error, never panics: over a million envelope-level cases
//! that pass the magic and version check, wrong versions, oversized input, and a body-level
//! fuzz of the postcard layer behind a correct checksum.

use crate::arbitrary::{G, encoded_samples};
use pillow_protocol::camera::*;
use pillow_protocol::edge_to_host::*;
use pillow_protocol::envelope::{decode_body, peek_header};
use pillow_protocol::host_to_edge::*;
use pillow_protocol::operator::*;
use pillow_protocol::sim::*;
use pillow_protocol::vision::*;
use pillow_protocol::*;
use rand::Rng;
use serde::de::DeserializeOwned;

/// Decodes `bytes` as the type of `kind`, returning whether it decoded.
fn decodes(kind: MessageKind, bytes: &[u8]) -> bool {
    match kind {
        MessageKind::Hello => decode::<Hello>(bytes).is_ok(),
        MessageKind::HelloRequest => decode::<HelloRequest>(bytes).is_ok(),
        MessageKind::Command => decode::<Command>(bytes).is_ok(),
        MessageKind::Heartbeat => decode::<Heartbeat>(bytes).is_ok(),
        MessageKind::CommandStatus => decode::<CommandStatus>(bytes).is_ok(),
        MessageKind::JointState => decode::<JointState>(bytes).is_ok(),
        MessageKind::RgbdFrame => decode::<RgbdFrameView<'_>>(bytes).is_ok(),
        MessageKind::CaptureRequest => decode::<CaptureRequest>(bytes).is_ok(),
        MessageKind::Observation => decode::<Observation>(bytes).is_ok(),
        MessageKind::TaskRequest => decode::<TaskRequest>(bytes).is_ok(),
        MessageKind::TaskReply => decode::<TaskReply>(bytes).is_ok(),
        MessageKind::TaskProgress => decode::<TaskProgress>(bytes).is_ok(),
        MessageKind::SimReset => decode::<SimReset>(bytes).is_ok(),
        MessageKind::SimResetReply => decode::<SimResetReply>(bytes).is_ok(),
        MessageKind::TruthRequest => decode::<TruthRequest>(bytes).is_ok(),
        MessageKind::Truth => decode::<Truth>(bytes).is_ok(),
    }
}

fn set_len(buf: &mut [u8], len: u32) {
    buf[5..9].copy_from_slice(&len.to_le_bytes());
}

fn reseal(buf: &mut [u8]) {
    let body_len = (buf.len() - HEADER_LEN) as u32;
    set_len(buf, body_len);
    let crc = crc32fast::hash(&buf[HEADER_LEN..]);
    buf[9..13].copy_from_slice(&crc.to_le_bytes());
}

#[test]
fn a_million_malformed_envelopes_all_fail() {
    let mut g = G::new(0x5eed);
    let mut cases = 0u64;
    let mut seed = 0;
    while cases < 1_050_000 {
        seed += 1;
        for (kind, valid) in encoded_samples(seed) {
            assert!(decodes(kind, &valid), "the sample itself must decode");
            for _ in 0..4 {
                let mut buf = valid.clone();
                match g.0.gen_range(0..6) {
                    // random body behind a valid header (stale checksum)
                    0 => {
                        let n = g.0.gen_range(0..200);
                        buf.truncate(HEADER_LEN);
                        buf.extend((0..n).map(|_| g.0.r#gen::<u8>()));
                        set_len(&mut buf, n as u32);
                        if buf[HEADER_LEN..] == valid[HEADER_LEN..] {
                            continue;
                        }
                    }
                    // one bit flipped anywhere after the version
                    1 => {
                        let i = g.0.gen_range(4..buf.len());
                        buf[i] ^= 1 << g.0.gen_range(0..8);
                        if i == 4 {
                            continue; // a flipped kind may name another kind; covered below
                        }
                    }
                    // truncated, header left as it was
                    2 => {
                        let n = g.0.gen_range(0..buf.len());
                        buf.truncate(n);
                    }
                    // truncated and resealed: the postcard layer must see the missing bytes
                    3 => {
                        if buf.len() == HEADER_LEN {
                            continue;
                        }
                        let n = g.0.gen_range(HEADER_LEN..buf.len());
                        buf.truncate(n);
                        reseal(&mut buf);
                    }
                    // the declared length edited
                    4 => {
                        let declared = u32::from_le_bytes(buf[5..9].try_into().unwrap());
                        let edited = match g.0.gen_range(0..3) {
                            0 => declared.wrapping_add(g.0.gen_range(1..1000)),
                            1 => declared.wrapping_sub(g.0.gen_range(1..1000)),
                            _ => g.0.r#gen(),
                        };
                        if edited == declared {
                            continue;
                        }
                        set_len(&mut buf, edited);
                    }
                    // a trailing byte appended, resealed: postcard must refuse the remainder
                    _ => {
                        buf.push(g.0.r#gen());
                        reseal(&mut buf);
                    }
                }
                assert!(peek_header(&buf).is_ok() || buf.len() < HEADER_LEN);
                assert!(!decodes(kind, &buf), "malformed {kind:?} decoded: {buf:02x?}");
                cases += 1;
            }
        }
    }
    assert!(cases >= 1_000_000);
}

#[test]
fn every_kind_mismatch_fails() {
    for (kind, valid) in encoded_samples(7) {
        for other in MessageKind::ALL {
            let mut buf = valid.clone();
            buf[4] = other as u8;
            assert_eq!(decodes(kind, &buf), other == kind, "{kind:?} read as {other:?}");
        }
    }
}

#[test]
fn wrong_versions_name_both() {
    for (kind, valid) in encoded_samples(3) {
        for v in [0u16, PROTOCOL_VERSION + 1, u16::MAX] {
            let mut buf = valid.clone();
            buf[2..4].copy_from_slice(&v.to_le_bytes());
            assert!(!decodes(kind, &buf));
            let err = decode::<Heartbeat>(&buf).unwrap_err();
            assert_eq!(
                err,
                DecodeError::VersionMismatch {
                    ours: PROTOCOL_VERSION,
                    theirs: v
                }
            );
            let text = err.to_string();
            assert!(text.contains(&v.to_string()) && text.contains(&PROTOCOL_VERSION.to_string()));
        }
    }
}

#[test]
fn bad_magic_and_short_input_fail() {
    assert_eq!(
        decode::<Heartbeat>(&[]).unwrap_err(),
        DecodeError::TooShort { len: 0 }
    );
    let mut buf = encode(&G::new(1).heartbeat()).unwrap();
    buf[0] = b'X';
    assert!(matches!(
        decode::<Heartbeat>(&buf),
        Err(DecodeError::BadMagic { .. })
    ));
}

#[test]
fn oversized_input_is_refused_before_decoding() {
    let big = vec![0u8; HEADER_LEN + MAX_CONTROL_BYTES + 1];
    assert!(matches!(
        decode::<Command>(&big),
        Err(DecodeError::TooLarge { .. })
    ));
    // the same size is fine for a frame's cap, and then fails later (bad magic)
    assert!(matches!(
        decode::<RgbdFrame>(&big),
        Err(DecodeError::BadMagic { .. })
    ));
    let huge = vec![0u8; HEADER_LEN + MAX_FRAME_BYTES + 1];
    assert!(matches!(
        decode::<RgbdFrame>(&huge),
        Err(DecodeError::TooLarge { .. })
    ));
    // encode refuses too
    let mut g = G::new(2);
    let mut status = g.status();
    status.state = CommandState::Failed("x".repeat(MAX_CONTROL_BYTES));
    assert!(matches!(encode(&status), Err(EncodeError::TooLarge { .. })));
}

/// Behind a correct checksum, arbitrary bodies reach postcard: it must never panic, and what
/// it accepts must be a message that re-encodes to the same body.
fn body_fuzz<M: Message + DeserializeOwned>(g: &mut G, valid: &[u8], n: usize) {
    let body = &valid[HEADER_LEN..];
    for _ in 0..n {
        let mut b = body.to_vec();
        match g.0.gen_range(0..3) {
            0 => {
                let len = g.0.gen_range(0..64);
                b = (0..len).map(|_| g.0.r#gen()).collect();
            }
            1 => {
                if !b.is_empty() {
                    let i = g.0.gen_range(0..b.len());
                    b[i] = g.0.r#gen();
                }
            }
            _ => {
                if !b.is_empty() {
                    let i = g.0.gen_range(0..b.len());
                    b.insert(i, g.0.r#gen());
                }
            }
        }
        if let Ok(m) = decode_body::<M>(&b) {
            let again = encode(&m).unwrap();
            let m2: M = decode(&again).unwrap();
            // compare bytes: a fuzzed float may be NaN, which is not equal to itself
            assert_eq!(encode(&m2).unwrap(), again);
        }
    }
}

#[test]
fn postcard_layer_never_panics_on_arbitrary_bodies() {
    let mut g = G::new(99);
    for seed in 0..40 {
        let mut s = G::new(seed);
        body_fuzz::<Hello>(&mut g, &encode(&s.hello()).unwrap(), 500);
        body_fuzz::<Command>(&mut g, &encode(&s.command()).unwrap(), 2000);
        body_fuzz::<Heartbeat>(&mut g, &encode(&s.heartbeat()).unwrap(), 500);
        body_fuzz::<CommandStatus>(&mut g, &encode(&s.status()).unwrap(), 1000);
        body_fuzz::<JointState>(&mut g, &encode(&s.joints()).unwrap(), 500);
        body_fuzz::<RgbdFrame>(&mut g, &encode(&s.frame()).unwrap(), 500);
        body_fuzz::<TaskRequest>(&mut g, &encode(&s.task()).unwrap(), 500);
        body_fuzz::<TaskProgress>(&mut g, &encode(&s.progress()).unwrap(), 500);
        body_fuzz::<SimReset>(&mut g, &encode(&s.sim_reset()).unwrap(), 500);
        body_fuzz::<Truth>(&mut g, &encode(&s.truth()).unwrap(), 500);
    }
}
