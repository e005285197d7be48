//! A bag's topics from its summary section — the channels, the statistics and each chunk's
//! message indexes — read by seeking, without decompressing a chunk: what `cnnslam info` shows
//! of a bag of any size at once, as `ros2 bag info` does.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{Read, Seek};
use std::path::Path;

use mcap::records::Record;
use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};

use crate::reader::TopicInfo;

/// The topics with their counts and time spans, in order of their first message; `None` when
/// the file has no complete summary (no statistics, a chunk without message indexes, messages
/// outside chunks, or an index that disagrees with the statistics) or it cannot be read: the
/// caller then reads the whole file.
pub fn topics_from_summary(path: &Path) -> Option<Vec<TopicInfo>> {
    let mut file = File::open(path).ok()?;
    let size = file.metadata().ok()?.len();
    // A summary whose length fields do not fit is not used: the file is read whole instead.
    if !crate::record_check::summary_is_sound(&mut file, size) {
        return None;
    }
    let mut reader = SummaryReader::new_with_options(
        SummaryReaderOptions::default()
            .with_file_size(size)
            .with_record_length_limit(crate::reader::RECORD_LIMIT),
    );
    let mut at = 0u64;
    loop {
        // The `mcap` crate's reader may panic on malformed input: then there is no summary
        // to use (the file is read whole instead, which reports what is wrong).
        let Some(event) = crate::contained::contained(|| reader.next_event())? else {
            break;
        };
        match event.ok()? {
            SummaryReadEvent::ReadRequest(n) => {
                // Never more than the file holds past here, whatever a length field says.
                let left = crate::reader::clamp(size.saturating_sub(at));
                let read = file.read(reader.insert(n.min(left))).ok()?;
                at += read as u64;
                reader.notify_read(read);
            }
            SummaryReadEvent::SeekRequest(to) => {
                at = file.seek(to).ok()?;
                reader.notify_seeked(at);
            }
        }
    }
    let summary = reader.finish()?;
    let stats = summary.stats.as_ref()?;
    let mut topics: BTreeMap<u16, TopicInfo> = BTreeMap::new();
    for chunk in &summary.chunk_indexes {
        for (&channel, &offset) in &chunk.message_index_offsets {
            for entry in read_message_index(&mut file, size, offset, channel)? {
                if let Some(t) = topics.get_mut(&channel) {
                    t.add(entry.log_time);
                    continue;
                }
                let c = summary.channels.get(&channel)?;
                let schema = c
                    .schema
                    .as_ref()
                    .map(|s| s.name.clone())
                    .unwrap_or_default();
                let first = TopicInfo::first(
                    c.topic.clone(),
                    schema,
                    c.message_encoding.clone(),
                    entry.log_time,
                );
                topics.insert(channel, first);
            }
        }
    }
    let count = |t: &TopicInfo| u64::try_from(t.messages).ok();
    let indexed: Option<u64> = topics.values().map(count).sum();
    let agrees = topics
        .iter()
        .all(|(id, t)| stats.channel_message_counts.get(id).copied() == count(t));
    if indexed != Some(stats.message_count) || !agrees {
        return None;
    }
    let mut topics: Vec<TopicInfo> = topics.into_values().collect();
    topics.sort_by_key(|t| t.first_ns);
    Some(topics)
}

/// The message index record of `channel` at `offset` of a file of `file_size` bytes: opcode,
/// length, then the record.
fn read_message_index(
    file: &mut File,
    file_size: u64,
    offset: u64,
    channel: u16,
) -> Option<Vec<mcap::records::MessageIndexEntry>> {
    file.seek(std::io::SeekFrom::Start(offset)).ok()?;
    let mut head = [0u8; 9];
    file.read_exact(&mut head).ok()?;
    let length = u64::from_le_bytes(head[1..9].try_into().ok()?);
    // A message index holds 16 bytes an entry; refuse a length the file cannot hold, and
    // any other record the offset may point at (a corrupt index).
    if length > file_size || head[0] != mcap::records::op::MESSAGE_INDEX {
        return None;
    }
    let mut body = vec![0u8; usize::try_from(length).ok()?];
    file.read_exact(&mut body).ok()?;
    match mcap::parse_record(head[0], &body).ok()? {
        Record::MessageIndex(index) if index.channel_id == channel => Some(index.records),
        _ => None,
    }
}

#[cfg(test)]
// Test arithmetic on small, known numbers: the casts cannot lose anything.
#[allow(
    clippy::cast_possible_truncation,
    clippy::cast_possible_wrap,
    clippy::cast_precision_loss,
    clippy::cast_sign_loss
)]
mod tests {
    use std::collections::BTreeMap;
    use std::io::BufWriter;

    use super::*;
    use crate::reader::scan;

    /// A bag of three topics over many small chunks; `indexed` false writes no summary.
    fn write_bag(path: &Path, indexed: bool) {
        let file = BufWriter::new(File::create(path).expect("create"));
        let mut writer = mcap::WriteOptions::new()
            .chunk_size(Some(600))
            .emit_summary_records(indexed)
            .emit_summary_offsets(indexed)
            .emit_statistics(indexed)
            .emit_chunk_indexes(indexed)
            .emit_message_indexes(indexed)
            .create(file)
            .expect("writer");
        let none = BTreeMap::new();
        let image = writer
            .add_schema("sensor_msgs/msg/Image", "ros2msg", b"")
            .expect("schema");
        let pose = writer
            .add_schema("geometry_msgs/msg/PoseStamped", "ros2msg", b"")
            .expect("schema");
        let channels = [
            writer
                .add_channel(image, "/rgb", "cdr", &none)
                .expect("channel"),
            writer
                .add_channel(pose, "/pose", "cdr", &none)
                .expect("channel"),
            writer
                .add_channel(image, "/depth", "cdr", &none)
                .expect("channel"),
        ];
        for i in 0..50u64 {
            for (k, &channel_id) in channels.iter().enumerate() {
                // /pose starts later and /depth ends earlier than /rgb.
                if (k == 1 && i < 5) || (k == 2 && i > 40) {
                    continue;
                }
                let header = mcap::records::MessageHeader {
                    channel_id,
                    sequence: u32::try_from(i).expect("small"),
                    log_time: 1_000_000_000 + i * 33_000_000 + k as u64,
                    publish_time: 0,
                };
                writer
                    .write_to_known_channel(&header, &[k as u8; 40])
                    .expect("message");
            }
        }
        writer.finish().expect("finish");
    }

    #[test]
    fn the_summary_gives_what_reading_the_whole_file_gives() {
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("indexed.mcap");
        write_bag(&path, true);
        let from_summary = topics_from_summary(&path).expect("a summary");
        let scanned = scan(&path, |_| {}).expect("scan");
        assert_eq!(from_summary, scanned);
        assert_eq!(
            from_summary.iter().map(|t| t.messages).collect::<Vec<_>>(),
            vec![50, 41, 45],
            "/rgb, /depth, then /pose (its first message is later)"
        );
    }

    #[test]
    fn without_a_summary_the_file_is_read_whole() {
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("plain.mcap");
        write_bag(&path, false);
        assert!(topics_from_summary(&path).is_none());
        let topics = crate::list_topics(&path).expect("topics");
        assert_eq!(topics.len(), 3);
        assert_eq!(topics[2].topic, "/pose");
        assert_eq!(topics[2].first_ns, 1_000_000_000 + 5 * 33_000_000 + 1);
    }
}
