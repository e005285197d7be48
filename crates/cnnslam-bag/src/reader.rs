//! Messages of an MCAP file in file order, streamed from disk (the whole bag is never in
//! memory): `mcap`'s sans-io linear reader fed from the file, chunks decompressed as they come.

use std::collections::HashMap;
use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};

use crate::error::{BagError, BagProblem};

/// One message with the names of what it is.
#[derive(Clone, Debug)]
pub struct BagMessage {
    pub topic: String,
    /// The schema's name (`sensor_msgs/msg/Image`).
    pub schema: String,
    /// The channel's message encoding (`cdr` for ROS 2).
    pub encoding: String,
    /// Position among its topic's messages, from 0.
    pub index: usize,
    /// Nanoseconds.
    pub log_time: u64,
    pub data: Vec<u8>,
}

struct ChannelInfo {
    topic: String,
    schema_id: u16,
    encoding: String,
}

/// Reads a bag's messages from start to end.
pub struct BagReader {
    path: PathBuf,
    file: File,
    reader: LinearReader,
    schemas: HashMap<u16, String>,
    channels: HashMap<u16, ChannelInfo>,
    counts: HashMap<u16, usize>,
    /// Messages read so far (for errors).
    read: usize,
    /// Bytes of the file not read yet.
    left: u64,
    /// The `mcap` crate's reader panicked on a malformed record: nothing more is read.
    broken: bool,
}

impl BagReader {
    pub fn open(path: &Path) -> Result<Self, BagError> {
        let file = File::open(path).map_err(|e| BagError::file(path, &e))?;
        let left = file.metadata().map_err(|e| BagError::file(path, &e))?.len();
        Ok(Self {
            path: path.to_owned(),
            file,
            reader: LinearReader::new_with_options(
                LinearReaderOptions::default().with_record_length_limit(RECORD_LIMIT),
            ),
            schemas: HashMap::new(),
            channels: HashMap::new(),
            counts: HashMap::new(),
            read: 0,
            left,
            broken: false,
        })
    }

    /// The next message, `None` at the end of the file.
    pub fn next_message(&mut self) -> Option<Result<BagMessage, BagError>> {
        loop {
            if self.broken {
                return None;
            }
            // mcap 0.25's reader can panic on a malformed chunk (an index past a short
            // slice): that is a corrupt file, not a crash of cnnslam.
            let reader = &mut self.reader;
            let event = match crate::contained::contained(move || {
                // Moved in, so that the event may borrow from the reader past the closure.
                let reader = reader;
                reader.next_event()
            }) {
                Some(None) => return None,
                Some(Some(Ok(e))) => e,
                Some(Some(Err(e))) => return Some(Err(self.corrupt(&e))),
                None => {
                    self.broken = true;
                    return Some(Err(
                        self.corrupt(&"a malformed record the MCAP reader cannot parse")
                    ));
                }
            };
            match event {
                LinearReadEvent::ReadRequest(need) => {
                    // The reader asks for what a record's length field says; never more than
                    // the file holds (a corrupt length of 2^60 must not be allocated: the
                    // short read then ends the file as truncated).
                    let buffer = self.reader.insert(need.min(clamp(self.left)));
                    match self.file.read(buffer) {
                        Ok(n) => {
                            self.left = self.left.saturating_sub(n as u64);
                            self.reader.notify_read(n);
                        }
                        Err(e) => return Some(Err(BagError::file(&self.path, &e))),
                    }
                }
                LinearReadEvent::Record { opcode, data } => {
                    if !crate::record_check::wanted(opcode) {
                        continue;
                    }
                    if let Err(e) = crate::record_check::check(opcode, data) {
                        return Some(Err(self.corrupt(&e)));
                    }
                    let record = match mcap::parse_record(opcode, data) {
                        Ok(r) => r,
                        Err(e) => {
                            let error = format!("{e}");
                            return Some(Err(self.corrupt(&error)));
                        }
                    };
                    match record {
                        Record::Schema { header, .. } => {
                            self.schemas.insert(header.id, header.name);
                        }
                        Record::Channel(c) => {
                            self.channels.insert(
                                c.id,
                                ChannelInfo {
                                    topic: c.topic,
                                    schema_id: c.schema_id,
                                    encoding: c.message_encoding,
                                },
                            );
                        }
                        Record::Message { header, data } => {
                            let Some(channel) = self.channels.get(&header.channel_id) else {
                                let error = format!(
                                    "a message on channel {} that was never declared",
                                    header.channel_id
                                );
                                return Some(Err(self.corrupt(&error)));
                            };
                            let count = self.counts.entry(header.channel_id).or_insert(0);
                            let message = BagMessage {
                                topic: channel.topic.clone(),
                                schema: self
                                    .schemas
                                    .get(&channel.schema_id)
                                    .cloned()
                                    .unwrap_or_default(),
                                encoding: channel.encoding.clone(),
                                index: *count,
                                log_time: header.log_time,
                                data: data.into_owned(),
                            };
                            *count += 1;
                            self.read += 1;
                            return Some(Ok(message));
                        }
                        _ => {}
                    }
                }
            }
        }
    }

    fn corrupt(&self, e: &dyn std::fmt::Display) -> BagError {
        BagError::new(
            &self.path,
            BagProblem::Corrupt {
                after: self.read,
                message: e.to_string(),
            },
        )
    }
}

/// A topic of a bag: its message type and how many messages it has.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TopicInfo {
    pub topic: String,
    pub schema: String,
    pub encoding: String,
    pub messages: usize,
    /// First and last log time, ns.
    pub first_ns: u64,
    pub last_ns: u64,
}

impl TopicInfo {
    /// A topic as its first message (at `log_time`, ns) shows it.
    pub(crate) fn first(topic: String, schema: String, encoding: String, log_time: u64) -> Self {
        Self {
            topic,
            schema,
            encoding,
            messages: 1,
            first_ns: log_time,
            last_ns: log_time,
        }
    }

    /// One more message, at `log_time`.
    pub(crate) fn add(&mut self, log_time: u64) {
        self.messages += 1;
        self.first_ns = self.first_ns.min(log_time);
        self.last_ns = self.last_ns.max(log_time);
    }
}

/// Every topic of the bag, in order of first appearance: from the summary section where the
/// bag has a complete one, else by reading the whole file.
pub fn list_topics(path: &Path) -> Result<Vec<TopicInfo>, BagError> {
    match crate::summary::topics_from_summary(path) {
        Some(topics) => Ok(topics),
        None => scan(path, |_| {}),
    }
}

/// Reads the whole file once: every message to `visit`, and every topic with its counts.
pub fn scan(path: &Path, mut visit: impl FnMut(&BagMessage)) -> Result<Vec<TopicInfo>, BagError> {
    let mut reader = BagReader::open(path)?;
    let mut topics: Vec<TopicInfo> = Vec::new();
    while let Some(m) = reader.next_message() {
        let m = m?;
        visit(&m);
        match topics.iter_mut().find(|t| t.topic == m.topic) {
            Some(t) => t.add(m.log_time),
            None => topics.push(TopicInfo::first(m.topic, m.schema, m.encoding, m.log_time)),
        }
    }
    Ok(topics)
}

/// The largest record, or chunk once decompressed, that a bag may hold (1 GiB): what a
/// corrupt length field can make the `mcap` crate reserve. Real ones are far smaller (a 4K
/// float depth image is 32 MiB; rosbag2 writes chunks of a few MiB).
pub(crate) const RECORD_LIMIT: usize = 1 << 30;

/// `bytes` as a buffer length (a file larger than memory can address is read in parts).
pub(crate) fn clamp(bytes: u64) -> usize {
    usize::try_from(bytes).unwrap_or(usize::MAX)
}
