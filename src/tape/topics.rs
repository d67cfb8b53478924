//! Finding the five streams among a tape's channels, by the contract's rules: by topic name
//! first (the defaults, or the names a pipeline file gives); when a topic is absent, by type —
//! the one channel of the expected type that no other configured topic claims. `/ins/fix` and
//! `/gnss/fix` share a type, so while both are absent neither is guessed, and neither's channel
//! is ever taken for the other.
//!
//! The optional streams of the contract's extensions (`/ins/imu_raw`) are found by their topic
//! name only, and only when the caller asks for them; their configured topics are claimed
//! whether asked for or not. `/ins/imu_raw` shares `/ins/imu`'s type, so neither is ever taken
//! for the other: an absent `/ins/imu` is never guessed from the raw topic, and an absent raw
//! topic is never guessed at all.
//!
//! Must not: check schemas or encodings (the reader does, with the layout check), guess
//! between several candidates, or guess an extension's stream by type.

use std::collections::BTreeMap;

use super::schema::normalize_type_name;
use super::summary::ChannelInfo;
use super::Stream;

/// Topic names of the streams (the contract's defaults unless a pipeline renames them).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicNames {
    pub imu: String,
    pub ins_fix: String,
    pub ins_velocity: String,
    pub gnss_fix: String,
    pub scanner_line: String,
    /// The extension's raw IMU topic.
    pub imu_raw: String,
}

impl Default for TopicNames {
    fn default() -> Self {
        TopicNames {
            imu: Stream::Imu.default_topic().to_string(),
            ins_fix: Stream::InsFix.default_topic().to_string(),
            ins_velocity: Stream::InsVelocity.default_topic().to_string(),
            gnss_fix: Stream::GnssFix.default_topic().to_string(),
            scanner_line: Stream::ScannerLine.default_topic().to_string(),
            imu_raw: Stream::ImuRaw.default_topic().to_string(),
        }
    }
}

impl TopicNames {
    /// The configured topic of `stream`.
    pub fn get(&self, stream: Stream) -> &str {
        match stream {
            Stream::Imu => &self.imu,
            Stream::InsFix => &self.ins_fix,
            Stream::InsVelocity => &self.ins_velocity,
            Stream::GnssFix => &self.gnss_fix,
            Stream::ScannerLine => &self.scanner_line,
            Stream::ImuRaw => &self.imu_raw,
        }
    }
}

/// Where one stream was found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Found {
    pub topic: String,
    /// The channels on that topic (usually one).
    pub channel_ids: Vec<u16>,
    /// True when found by type because the configured topic is absent.
    pub by_type: bool,
}

/// The streams found, and how the absent ones were looked for.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Resolution {
    pub found: BTreeMap<Stream, Found>,
    /// One line per decision worth telling: a stream taken by type, a guess refused.
    pub notes: Vec<String>,
}

impl Resolution {
    /// The stream a channel was assigned to, if any.
    pub fn stream_of(&self, channel_id: u16) -> Option<Stream> {
        self.found.iter().find(|(_, f)| f.channel_ids.contains(&channel_id)).map(|(s, _)| *s)
    }
}

fn has_type(c: &ChannelInfo, stream: Stream) -> bool {
    normalize_type_name(&c.schema_name) == normalize_type_name(stream.msg_type().schema_name())
}

/// Assigns channels to the contract's streams and to the `extensions` asked for.
pub fn resolve(channels: &[ChannelInfo], names: &TopicNames, extensions: &[Stream]) -> Resolution {
    let mut r = Resolution::default();
    let on_topic = |topic: &str| -> Vec<u16> { channels.iter().filter(|c| c.topic == topic).map(|c| c.id).collect() };
    for s in Stream::ALL {
        let ids = on_topic(names.get(s));
        if !ids.is_empty() {
            r.found.insert(s, Found { topic: names.get(s).to_string(), channel_ids: ids, by_type: false });
        }
    }
    for s in Stream::EXTENSIONS.into_iter().filter(|s| extensions.contains(s)) {
        let topic = names.get(s);
        let ids = on_topic(topic);
        if let Some(o) = Stream::ALL.into_iter().find(|o| names.get(*o) == topic) {
            r.notes.push(format!(
                "{topic} is configured for both {} and {}: not read as {}",
                o.name(),
                s.name(),
                s.name()
            ));
        } else if !ids.is_empty() {
            r.found.insert(s, Found { topic: topic.to_string(), channel_ids: ids, by_type: false });
        }
    }
    // Every configured topic is claimed, the extensions' too, asked for or not.
    let claimed: Vec<&str> = Stream::KNOWN.iter().map(|s| names.get(*s)).collect();
    for s in Stream::ALL {
        if r.found.contains_key(&s) {
            continue;
        }
        let rival =
            Stream::ALL.into_iter().find(|o| *o != s && o.msg_type() == s.msg_type() && !r.found.contains_key(o));
        let mut topics: Vec<&str> = channels
            .iter()
            .filter(|c| has_type(c, s) && !claimed.contains(&c.topic.as_str()))
            .map(|c| c.topic.as_str())
            .collect();
        topics.sort_unstable();
        topics.dedup();
        let wanted = names.get(s);
        let ty = s.msg_type().schema_name();
        match (topics.as_slice(), rival) {
            ([], _) => {}
            ([_], Some(o)) | ([_, _, ..], Some(o)) => r.notes.push(format!(
                "{wanted} is absent; not guessing it from the {ty} channels {topics:?} because {} is absent too and \
                 shares the type",
                names.get(o)
            )),
            ([topic], None) => {
                r.notes.push(format!("{wanted} is absent; using {topic}, the only other {ty} channel"));
                let ids = on_topic(topic);
                r.found.insert(s, Found { topic: topic.to_string(), channel_ids: ids, by_type: true });
            }
            (many, None) => {
                r.notes.push(format!("{wanted} is absent; several {ty} channels could stand for it: {many:?}"));
            }
        }
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tape::msg::MsgType;

    fn channel(id: u16, topic: &str, ty: MsgType) -> ChannelInfo {
        ChannelInfo {
            id,
            topic: topic.to_string(),
            message_encoding: "cdr".into(),
            schema_name: ty.schema_name().into(),
            schema_encoding: "ros2msg".into(),
            schema_text: ty.schema_text(),
            has_qos: false,
            message_count: None,
        }
    }

    #[test]
    fn default_names_win() {
        let ch = vec![channel(1, "/ins/imu", MsgType::Imu), channel(2, "/other/imu", MsgType::Imu)];
        let r = resolve(&ch, &TopicNames::default(), &[]);
        assert_eq!(r.found[&Stream::Imu].channel_ids, vec![1]);
        assert!(!r.found[&Stream::Imu].by_type);
    }

    #[test]
    fn an_absent_topic_is_found_by_its_unique_type() {
        let ch = vec![channel(1, "/novatel/imu", MsgType::Imu), channel(2, "/cam/line", MsgType::Image)];
        let r = resolve(&ch, &TopicNames::default(), &[]);
        assert_eq!(r.found[&Stream::Imu].topic, "/novatel/imu");
        assert!(r.found[&Stream::Imu].by_type);
        assert_eq!(r.found[&Stream::ScannerLine].topic, "/cam/line");
        assert_eq!(r.notes.len(), 2);
    }

    #[test]
    fn ins_fix_and_gnss_fix_are_never_taken_for_one_another() {
        // Only /gnss/fix present: /ins/fix stays absent.
        let r = resolve(&[channel(1, "/gnss/fix", MsgType::NavSatFix)], &TopicNames::default(), &[]);
        assert!(!r.found.contains_key(&Stream::InsFix));
        assert_eq!(r.found[&Stream::GnssFix].channel_ids, vec![1]);
        // Both absent, one NavSatFix channel: ambiguous, neither guessed.
        let r = resolve(&[channel(1, "/fix", MsgType::NavSatFix)], &TopicNames::default(), &[]);
        assert!(r.found.is_empty(), "{r:?}");
        // /gnss/fix present, /ins/fix absent, one other NavSatFix channel: that one is /ins/fix.
        let ch = vec![channel(1, "/gnss/fix", MsgType::NavSatFix), channel(2, "/nav/fix", MsgType::NavSatFix)];
        let r = resolve(&ch, &TopicNames::default(), &[]);
        assert_eq!(r.found[&Stream::InsFix].topic, "/nav/fix");
        assert_eq!(r.found[&Stream::GnssFix].topic, "/gnss/fix");
    }

    #[test]
    fn several_candidates_are_not_guessed_between() {
        let ch = vec![channel(1, "/a", MsgType::Imu), channel(2, "/b", MsgType::Imu)];
        let r = resolve(&ch, &TopicNames::default(), &[]);
        assert!(!r.found.contains_key(&Stream::Imu));
        assert!(r.notes[0].contains("several"));
    }

    #[test]
    fn ins_imu_and_ins_imu_raw_are_never_taken_for_one_another() {
        let raw = |id| channel(id, "/ins/imu_raw", MsgType::Imu);
        let all = [Stream::ImuRaw];
        // Both present: each on its own topic; the raw one only when asked for.
        let ch = vec![channel(1, "/ins/imu", MsgType::Imu), raw(2)];
        let r = resolve(&ch, &TopicNames::default(), &all);
        assert_eq!(
            (r.found[&Stream::Imu].channel_ids.clone(), r.found[&Stream::ImuRaw].channel_ids.clone()),
            (vec![1], vec![2])
        );
        let r = resolve(&ch, &TopicNames::default(), &[]);
        assert_eq!(r.found[&Stream::Imu].channel_ids, vec![1]);
        assert!(!r.found.contains_key(&Stream::ImuRaw) && r.notes.is_empty(), "{r:?}");
        // /ins/imu absent, only the raw topic: /ins/imu stays absent, asked for the raw or not.
        for asked in [&all[..], &[]] {
            let r = resolve(&[raw(2)], &TopicNames::default(), asked);
            assert!(!r.found.contains_key(&Stream::Imu), "{r:?}");
        }
        // /ins/imu absent, a renamed IMU beside the raw topic: that one is /ins/imu.
        let ch = vec![channel(1, "/novatel/imu", MsgType::Imu), raw(2)];
        let r = resolve(&ch, &TopicNames::default(), &all);
        assert_eq!(r.found[&Stream::Imu].topic, "/novatel/imu");
        assert_eq!(r.found[&Stream::ImuRaw].channel_ids, vec![2]);
        // The raw topic absent, another IMU channel beside /ins/imu: never guessed for it.
        let ch = vec![channel(1, "/ins/imu", MsgType::Imu), channel(2, "/novatel/imu_200hz", MsgType::Imu)];
        let r = resolve(&ch, &TopicNames::default(), &all);
        assert!(!r.found.contains_key(&Stream::ImuRaw), "{r:?}");
        // Renamed: found under its new name, and the default name is then an ordinary channel.
        let names = TopicNames { imu_raw: "/novatel/imu_200hz".into(), ..TopicNames::default() };
        let r = resolve(&ch, &names, &all);
        assert_eq!(r.found[&Stream::ImuRaw].channel_ids, vec![2]);
        // One topic configured for both: not read as the raw IMU.
        let names = TopicNames { imu_raw: "/ins/imu".into(), ..TopicNames::default() };
        let r = resolve(&ch, &names, &all);
        assert_eq!(r.found[&Stream::Imu].channel_ids, vec![1]);
        assert!(!r.found.contains_key(&Stream::ImuRaw), "{r:?}");
        assert!(r.notes[0].contains("both"), "{:?}", r.notes);
    }
}
