//! Merging messages by header stamp across channels within a bounded reorder window. A message
//! is held until a message at least one window newer has arrived, then passed on in stamp
//! order, so the memory held is one window of messages whatever the tape's length. A message
//! that arrives later than the window allows is reported with its index and stamp, and
//! dropped only when newer messages were already passed on; a repeated stamp within a stream
//! is reported and the later copy dropped.
//!
//! Must not: decode, or reorder beyond the window (that would need the whole tape in memory).

use std::collections::VecDeque;
use std::sync::Arc;

use super::error::TapeProblem;
use super::{Stream, TapeMessage};

/// A held message and its sort key.
struct Held {
    key: (i64, u64),
    /// Boxed: a queue of small entries shifts cheaply, and a message is moved once in, once out.
    msg: Box<TapeMessage>,
}

/// The reorder buffer.
pub(crate) struct Merger {
    /// The held messages sorted by (stamp, file index). Tapes are nearly in order, so a new
    /// message almost always goes at the back: O(1), where a heap would sift every time.
    queue: VecDeque<Held>,
    window_ns: i64,
    /// The newest stamp seen so far.
    newest: Option<i64>,
    /// The stamp of the last message passed on (nothing older can be passed on any more).
    frontier: Option<i64>,
    /// Per stream: stamp and file index of the last message passed on, and how many were.
    last: [Option<(i64, u64)>; 6],
    seq: [u64; 6],
    /// Per stream, the topic that problems name (one per stream, so not held per message).
    topics: [Arc<str>; 6],
}

fn stream_slot(s: Stream) -> usize {
    match s {
        Stream::Imu => 0,
        Stream::InsFix => 1,
        Stream::InsVelocity => 2,
        Stream::GnssFix => 3,
        Stream::ScannerLine => 4,
        Stream::ImuRaw => 5,
    }
}

impl Merger {
    /// A merger over `window_ns`; `topic_of` names each stream's topic in problems.
    pub(crate) fn new(window_ns: i64, topic_of: impl Fn(Stream) -> Arc<str>) -> Self {
        Merger {
            queue: VecDeque::new(),
            window_ns: window_ns.max(0),
            newest: None,
            frontier: None,
            last: [None; 6],
            seq: [0; 6],
            topics: Stream::KNOWN.map(topic_of),
        }
    }

    /// Takes in a message in file order; returns a problem if it is out of order beyond the
    /// window (then it is dropped when it can no longer be placed in order).
    pub(crate) fn push(&mut self, msg: Box<TapeMessage>) -> Option<TapeProblem> {
        let stamp = msg.stamp.0;
        let newest = self.newest.map_or(stamp, |n| n.max(stamp));
        self.newest = Some(newest);
        let behind_ns = newest.saturating_sub(stamp);
        let dropped = self.frontier.is_some_and(|f| stamp < f);
        let problem = (behind_ns > self.window_ns).then(|| TapeProblem::OutOfOrder {
            index: msg.index,
            topic: self.topics[stream_slot(msg.body.stream())].to_string(),
            stamp: msg.stamp,
            behind_s: behind_ns as f64 * 1e-9,
            window_s: self.window_ns as f64 * 1e-9,
            dropped,
        });
        if !dropped {
            let held = Held { key: (stamp, msg.index), msg };
            match self.queue.back() {
                Some(last) if last.key > held.key => {
                    let at = self.queue.partition_point(|h| h.key < held.key);
                    self.queue.insert(at, held);
                }
                _ => self.queue.push_back(held),
            }
        }
        problem
    }

    /// Passes on the oldest held message if it is at least one window older than the newest,
    /// or (when `draining`, at the end of the tape) any held message.
    pub(crate) fn pop(&mut self, draining: bool) -> Option<Result<Box<TapeMessage>, TapeProblem>> {
        let oldest = self.queue.front()?.key.0;
        let ready = draining || self.newest.is_some_and(|n| n.saturating_sub(oldest) >= self.window_ns);
        if !ready {
            return None;
        }
        let Held { mut msg, .. } = self.queue.pop_front()?;
        self.frontier = Some(msg.stamp.0);
        let s = stream_slot(msg.body.stream());
        if let Some((stamp, first_index)) = self.last[s] {
            if stamp == msg.stamp.0 {
                return Some(Err(TapeProblem::DuplicateStamp {
                    index: msg.index,
                    topic: self.topics[s].to_string(),
                    stamp: msg.stamp,
                    first_index,
                }));
            }
        }
        self.last[s] = Some((msg.stamp.0, msg.index));
        msg.seq = self.seq[s];
        self.seq[s] += 1;
        Some(Ok(msg))
    }

    /// How many messages are held.
    #[cfg(test)]
    pub(crate) fn held(&self) -> usize {
        self.queue.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tape::msg::{Header, TwistStamped};
    use crate::tape::Body;
    use crate::time::UtcNs;

    fn msg(index: u64, stamp_ms: i64) -> TapeMessage {
        let stamp = UtcNs(stamp_ms * 1_000_000);
        let body = Body::InsVelocity(TwistStamped { header: Header::at(stamp, ""), ..Default::default() });
        TapeMessage { index, seq: 0, stamp, log_time_ns: 0, body }
    }

    fn run(stamps_ms: &[i64], window_ms: i64) -> (Vec<(u64, u64)>, Vec<TapeProblem>, usize) {
        let mut m = Merger::new(window_ms * 1_000_000, |s| s.default_topic().into());
        let (mut out, mut problems, mut most_held) = (Vec::new(), Vec::new(), 0);
        for (i, &s) in stamps_ms.iter().enumerate() {
            problems.extend(m.push(Box::new(msg(i as u64, s))));
            most_held = most_held.max(m.held());
            while let Some(r) = m.pop(false) {
                match r {
                    Ok(x) => out.push((x.index, x.seq)),
                    Err(p) => problems.push(p),
                }
            }
        }
        while let Some(r) = m.pop(true) {
            match r {
                Ok(x) => out.push((x.index, x.seq)),
                Err(p) => problems.push(p),
            }
        }
        (out, problems, most_held)
    }

    #[test]
    fn reorders_within_the_window_holding_one_window() {
        // 20 ms steps, every pair swapped; 100 ms window holds about 6 messages.
        let stamps: Vec<i64> = (0..1000).map(|i| if i % 2 == 0 { (i + 1) * 20 } else { (i - 1) * 20 }).collect();
        let (out, problems, most_held) = run(&stamps, 100);
        assert!(problems.is_empty());
        let order: Vec<u64> = out.iter().map(|o| o.0).collect();
        let expected: Vec<u64> = (0..1000).map(|i| if i % 2 == 0 { i + 1 } else { i - 1 }).collect();
        assert_eq!(order, expected);
        assert!(out.iter().enumerate().all(|(i, o)| o.1 == i as u64));
        assert!(most_held <= 8, "held {most_held}");
    }

    #[test]
    fn late_messages_and_duplicates_are_reported_with_their_index() {
        let (out, problems, _) = run(&[0, 20, 40, 5000, 5020, 30, 5040, 5040], 100);
        assert_eq!(out.len(), 6);
        assert!(matches!(problems[0], TapeProblem::OutOfOrder { index: 5, dropped: true, .. }), "{problems:?}");
        assert!(matches!(problems[1], TapeProblem::DuplicateStamp { index: 7, first_index: 6, .. }), "{problems:?}");
    }
}
