//! The envelope: exactly one `encode` and one `decode` for every message on every key.
//!
//! Layout (little endian): magic `b"PW"` (2) · protocol version u16 · message kind u8 ·
//! body length u32 · CRC-32 (IEEE) of the body u32 · body (postcard). Decode checks, in this
//! order: size cap (before anything else is read), header length, magic, version (a mismatch
//! names both), kind, declared length against the actual length (truncation and trailing bytes),
//! checksum, then the postcard body, which must consume the body exactly. The checksum is what
//! makes a bit flip an error rather than a different valid message.

use serde::{Deserialize, Serialize};

/// First two bytes of every message.
pub const MAGIC: [u8; 2] = *b"PW";
/// Bumped by every change to the layout of any message (see `docs/protocol.md`).
pub const PROTOCOL_VERSION: u16 = 3;
/// Magic, version, kind, body length, checksum.
pub const HEADER_LEN: usize = 2 + 2 + 1 + 4 + 4;
/// Cap on the body of any control message (commands, status, hello, tasks, ...).
pub const MAX_CONTROL_BYTES: usize = 256 * 1024;
/// Cap on the body of a camera frame (a raw 1920×1080 RGB + 1280×720 depth fits).
pub const MAX_FRAME_BYTES: usize = 16 * 1024 * 1024;

/// Which message a buffer holds; one kind per message type, one message type per key.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum MessageKind {
    Hello = 1,
    Command = 2,
    Heartbeat = 3,
    CommandStatus = 4,
    JointState = 5,
    RgbdFrame = 6,
    CaptureRequest = 7,
    Observation = 8,
    TaskRequest = 9,
    TaskReply = 10,
    TaskProgress = 11,
    SimReset = 12,
    SimResetReply = 13,
    TruthRequest = 14,
    Truth = 15,
    HelloRequest = 16,
}

impl MessageKind {
    pub const ALL: [MessageKind; 16] = [
        MessageKind::Hello,
        MessageKind::Command,
        MessageKind::Heartbeat,
        MessageKind::CommandStatus,
        MessageKind::JointState,
        MessageKind::RgbdFrame,
        MessageKind::CaptureRequest,
        MessageKind::Observation,
        MessageKind::TaskRequest,
        MessageKind::TaskReply,
        MessageKind::TaskProgress,
        MessageKind::SimReset,
        MessageKind::SimResetReply,
        MessageKind::TruthRequest,
        MessageKind::Truth,
        MessageKind::HelloRequest,
    ];

    pub fn from_u8(v: u8) -> Option<MessageKind> {
        MessageKind::ALL.iter().copied().find(|k| *k as u8 == v)
    }
}

/// A type that travels in an envelope.
pub trait Message: Serialize {
    const KIND: MessageKind;
    /// Largest body accepted for this type.
    const MAX_BYTES: usize = MAX_CONTROL_BYTES;
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EncodeError {
    #[error("{kind:?} message body is {len} bytes, over the {max}-byte cap")]
    TooLarge {
        kind: MessageKind,
        len: usize,
        max: usize,
    },
    #[error("cannot serialise {kind:?}: {reason}")]
    Serialize { kind: MessageKind, reason: String },
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    #[error("message of {len} bytes is over the {max}-byte cap for {kind:?}")]
    TooLarge {
        kind: MessageKind,
        len: usize,
        max: usize,
    },
    #[error("message of {len} bytes is shorter than the {HEADER_LEN}-byte header")]
    TooShort { len: usize },
    #[error("bad magic {found:02x?}: not a pillow-protocol message")]
    BadMagic { found: [u8; 2] },
    #[error(
        "protocol version mismatch: the sender speaks version {theirs}, this build speaks version {ours}; run the same release on both ends"
    )]
    VersionMismatch { ours: u16, theirs: u16 },
    #[error("expected a {expected:?} message, got kind {found}")]
    WrongKind { expected: MessageKind, found: u8 },
    #[error("header declares a {declared}-byte body but {actual} bytes follow")]
    LengthMismatch { declared: usize, actual: usize },
    #[error("checksum mismatch: header {header:08x}, body {body:08x}")]
    Checksum { header: u32, body: u32 },
    #[error("malformed {kind:?} body: {reason}")]
    Body { kind: MessageKind, reason: String },
    #[error("{kind:?} body has {count} trailing bytes")]
    TrailingBytes { kind: MessageKind, count: usize },
}

/// The parsed header of a buffer, for tools that must look before they decode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    pub version: u16,
    pub kind: u8,
    pub body_len: u32,
    pub checksum: u32,
}

/// Serialises a message into a new buffer.
pub fn encode<M: Message>(message: &M) -> Result<Vec<u8>, EncodeError> {
    let mut out = Vec::with_capacity(HEADER_LEN + 64);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&PROTOCOL_VERSION.to_le_bytes());
    out.push(M::KIND as u8);
    out.extend_from_slice(&[0; 8]); // length and checksum, patched below
    let mut out = postcard::to_extend(message, out).map_err(|e| EncodeError::Serialize {
        kind: M::KIND,
        reason: e.to_string(),
    })?;
    let body_len = out.len() - HEADER_LEN;
    if body_len > M::MAX_BYTES {
        return Err(EncodeError::TooLarge {
            kind: M::KIND,
            len: body_len,
            max: M::MAX_BYTES,
        });
    }
    let checksum = crc32fast::hash(&out[HEADER_LEN..]);
    out[5..9].copy_from_slice(&(body_len as u32).to_le_bytes());
    out[9..13].copy_from_slice(&checksum.to_le_bytes());
    Ok(out)
}

/// Reads the header without checking kind or body.
pub fn peek_header(bytes: &[u8]) -> Result<Header, DecodeError> {
    let header: &[u8; HEADER_LEN] = bytes
        .get(..HEADER_LEN)
        .and_then(|h| h.try_into().ok())
        .ok_or(DecodeError::TooShort { len: bytes.len() })?;
    let [m0, m1, v0, v1, kind, l0, l1, l2, l3, c0, c1, c2, c3] = *header;
    if [m0, m1] != MAGIC {
        return Err(DecodeError::BadMagic { found: [m0, m1] });
    }
    let version = u16::from_le_bytes([v0, v1]);
    if version != PROTOCOL_VERSION {
        return Err(DecodeError::VersionMismatch {
            ours: PROTOCOL_VERSION,
            theirs: version,
        });
    }
    Ok(Header {
        version,
        kind,
        body_len: u32::from_le_bytes([l0, l1, l2, l3]),
        checksum: u32::from_le_bytes([c0, c1, c2, c3]),
    })
}

/// Parses one message of type `M`. Borrowing types (`RgbdFrameView`) point into `bytes`.
pub fn decode<'a, M: Message + Deserialize<'a>>(bytes: &'a [u8]) -> Result<M, DecodeError> {
    let max = M::MAX_BYTES;
    if bytes.len() > HEADER_LEN + max {
        return Err(DecodeError::TooLarge {
            kind: M::KIND,
            len: bytes.len(),
            max: HEADER_LEN + max,
        });
    }
    let header = peek_header(bytes)?;
    if header.kind != M::KIND as u8 {
        return Err(DecodeError::WrongKind {
            expected: M::KIND,
            found: header.kind,
        });
    }
    let body = bytes.get(HEADER_LEN..).unwrap_or_default();
    if header.body_len as usize != body.len() {
        return Err(DecodeError::LengthMismatch {
            declared: header.body_len as usize,
            actual: body.len(),
        });
    }
    let actual = crc32fast::hash(body);
    if actual != header.checksum {
        return Err(DecodeError::Checksum {
            header: header.checksum,
            body: actual,
        });
    }
    decode_body(body)
}

/// Parses a body that passed the envelope checks. Public for the fuzz target and the
/// robustness tests, which feed it arbitrary bytes directly.
pub fn decode_body<'a, M: Message + Deserialize<'a>>(body: &'a [u8]) -> Result<M, DecodeError> {
    let (message, rest) = postcard::take_from_bytes::<M>(body).map_err(|e| DecodeError::Body {
        kind: M::KIND,
        reason: e.to_string(),
    })?;
    if !rest.is_empty() {
        return Err(DecodeError::TrailingBytes {
            kind: M::KIND,
            count: rest.len(),
        });
    }
    Ok(message)
}
