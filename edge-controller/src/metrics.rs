//! Counters and timings the node keeps for operators and benchmarks: malformed messages
//! (each kind logged once, all counted), the time from a command's arrival to its first robot
//! write, and the deadman's stops. No I/O beyond logging.

use pillow_protocol::DecodeError;
use std::collections::{HashSet, VecDeque};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// How many timings are kept (the newest).
const KEPT: usize = 4096;

#[derive(Debug, Default)]
pub struct Metrics {
    bad_messages: AtomicU64,
    logged: Mutex<HashSet<(String, String)>>,
    first_write: Mutex<VecDeque<Duration>>,
    deadman_stops: AtomicU64,
    deadman_silence: Mutex<VecDeque<Duration>>,
}

fn kind_of(e: &DecodeError) -> &'static str {
    match e {
        DecodeError::TooLarge { .. } => "too large",
        DecodeError::TooShort { .. } => "too short",
        DecodeError::BadMagic { .. } => "bad magic",
        DecodeError::VersionMismatch { .. } => "version mismatch",
        DecodeError::WrongKind { .. } => "wrong kind",
        DecodeError::LengthMismatch { .. } => "length mismatch",
        DecodeError::Checksum { .. } => "checksum",
        DecodeError::Body { .. } => "malformed body",
        DecodeError::TrailingBytes { .. } => "trailing bytes",
    }
}

fn push(queue: &Mutex<VecDeque<Duration>>, value: Duration) {
    let mut q = queue.lock().unwrap_or_else(|p| p.into_inner());
    if q.len() >= KEPT {
        q.pop_front();
    }
    q.push_back(value);
}

fn all(queue: &Mutex<VecDeque<Duration>>) -> Vec<Duration> {
    queue
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .iter()
        .copied()
        .collect()
}

impl Metrics {
    /// A message on `key` that could not be decoded: counted; logged once per key and kind of
    /// failure (WARN), later ones at DEBUG.
    pub fn bad_message(&self, key: &str, error: &DecodeError) {
        let count = self.bad_messages.fetch_add(1, Ordering::Relaxed) + 1;
        let first = self
            .logged
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .insert((key.to_owned(), kind_of(error).to_owned()));
        if first {
            tracing::warn!(%key, total = count, "ignoring a malformed message: {error} (further ones of this kind are counted, not logged)");
        } else {
            tracing::debug!(%key, total = count, "ignoring a malformed message: {error}");
        }
    }

    /// Messages ignored because they did not decode.
    pub fn bad_messages(&self) -> u64 {
        self.bad_messages.load(Ordering::Relaxed)
    }

    pub fn record_first_write(&self, after_arrival: Duration) {
        push(&self.first_write, after_arrival);
    }

    /// Command arrival → first robot write, newest last.
    pub fn first_write_latencies(&self) -> Vec<Duration> {
        all(&self.first_write)
    }

    pub fn record_deadman(&self, silent_for: Duration) {
        self.deadman_stops.fetch_add(1, Ordering::Relaxed);
        push(&self.deadman_silence, silent_for);
    }

    pub fn deadman_stops(&self) -> u64 {
        self.deadman_stops.load(Ordering::Relaxed)
    }

    /// For each deadman stop: the owner's silence when register 110 had been written.
    pub fn deadman_silences(&self) -> Vec<Duration> {
        all(&self.deadman_silence)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_messages_are_counted_every_time() {
        let m = Metrics::default();
        for _ in 0..3 {
            m.bad_message("k", &DecodeError::TooShort { len: 1 });
        }
        m.bad_message("k", &DecodeError::VersionMismatch { ours: 1, theirs: 2 });
        assert_eq!(m.bad_messages(), 4);
        assert_eq!(m.logged.lock().unwrap().len(), 2);
        m.record_first_write(Duration::from_micros(300));
        assert_eq!(m.first_write_latencies(), vec![Duration::from_micros(300)]);
    }
}
