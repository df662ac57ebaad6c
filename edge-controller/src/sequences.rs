//! Sequence numbers: each sender's commands carry strictly increasing numbers, and a repeated
//! one is not executed again: its last status is replayed. Pure state: no I/O.

use pillow_protocol::edge_to_host::CommandState;
use pillow_protocol::keys::HostId;
use std::collections::{HashMap, VecDeque};

/// How many recent commands per sender keep their status for replay.
pub const REMEMBERED_PER_SENDER: usize = 64;
/// How many senders are remembered (the oldest is forgotten first).
pub const REMEMBERED_SENDERS: usize = 64;

/// What to do with an arriving sequence number.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// Never seen: execute it.
    New,
    /// Seen: replay this status, do nothing else.
    Replay(CommandState),
    /// At or below the last one seen from this sender, and no status remembered for it.
    Stale { last: u64 },
}

#[derive(Debug, Default)]
struct Sender {
    last: u64,
    seen_any: bool,
    recent: VecDeque<(u64, CommandState)>,
    touched: u64,
}

/// Each sender's recent sequence numbers and their latest status.
#[derive(Debug, Default)]
pub struct History {
    senders: HashMap<HostId, Sender>,
    clock: u64,
}

impl History {
    /// Classifies `sequence` from `sender`, and records it when it is new.
    pub fn arrive(&mut self, sender: &HostId, sequence: u64) -> Verdict {
        self.clock += 1;
        if !self.senders.contains_key(sender)
            && self.senders.len() >= REMEMBERED_SENDERS
            && let Some(oldest) = self
                .senders
                .iter()
                .min_by_key(|(_, s)| s.touched)
                .map(|(h, _)| h.clone())
        {
            self.senders.remove(&oldest);
        }
        let entry = self.senders.entry(sender.clone()).or_default();
        entry.touched = self.clock;
        if let Some((_, state)) = entry.recent.iter().find(|(s, _)| *s == sequence) {
            return Verdict::Replay(state.clone());
        }
        if entry.seen_any && sequence <= entry.last {
            return Verdict::Stale { last: entry.last };
        }
        entry.last = sequence;
        entry.seen_any = true;
        Verdict::New
    }

    /// Remembers the latest status of a command (for replay).
    pub fn record(&mut self, sender: &HostId, sequence: u64, state: &CommandState) {
        let entry = self.senders.entry(sender.clone()).or_default();
        if let Some(slot) = entry.recent.iter_mut().find(|(s, _)| *s == sequence) {
            slot.1 = state.clone();
            return;
        }
        entry.recent.push_back((sequence, state.clone()));
        while entry.recent.len() > REMEMBERED_PER_SENDER {
            entry.recent.pop_front();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn repeats_replay_and_old_numbers_are_stale() {
        let mut h = History::default();
        let a = HostId::new("a").unwrap();
        let b = HostId::new("b").unwrap();
        assert_eq!(h.arrive(&a, 5), Verdict::New);
        h.record(&a, 5, &CommandState::Accepted);
        h.record(&a, 5, &CommandState::Done);
        assert_eq!(h.arrive(&a, 5), Verdict::Replay(CommandState::Done));
        assert_eq!(h.arrive(&a, 3), Verdict::Stale { last: 5 });
        // numbers are per sender
        assert_eq!(h.arrive(&b, 1), Verdict::New);
        assert_eq!(h.arrive(&a, 6), Verdict::New);
        // a number whose status was never recorded is still not run twice
        assert_eq!(h.arrive(&a, 6), Verdict::Stale { last: 6 });
        assert_eq!(h.arrive(&a, 0), Verdict::Stale { last: 6 });
    }

    #[test]
    fn memory_is_bounded() {
        let mut h = History::default();
        let a = HostId::new("a").unwrap();
        for s in 0..200 {
            assert_eq!(h.arrive(&a, s), Verdict::New);
            h.record(&a, s, &CommandState::Done);
        }
        assert_eq!(h.arrive(&a, 199), Verdict::Replay(CommandState::Done));
        assert_eq!(h.arrive(&a, 10), Verdict::Stale { last: 199 });
        for k in 0..(REMEMBERED_SENDERS + 10) {
            let s = HostId::new(format!("s{k}")).unwrap();
            h.arrive(&s, 1);
        }
        assert!(h.senders.len() <= REMEMBERED_SENDERS);
    }
}
