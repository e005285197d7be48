//! A check of the length fields inside an MCAP record before the `mcap` crate parses it:
//! its parser reserves what a string's or a byte array's length field says before reading
//! (binrw's `count`), so a corrupt 2³² − 1 in a record of a few bytes would reserve 4 GiB.
//! The stream reader parses only the records cnnslam reads (schemas, channels, messages);
//! the summary reader parses the header and the summary section, which [`summary_is_sound`]
//! checks first.

use mcap::records::op;

/// Reads little-endian fields of a record body, failing when one would run past its end.
struct Fields<'a> {
    body: &'a [u8],
    at: usize,
}

impl Fields<'_> {
    fn skip(&mut self, n: usize, what: &str) -> Result<(), String> {
        match self.at.checked_add(n) {
            Some(end) if end <= self.body.len() => {
                self.at = end;
                Ok(())
            }
            _ => Err(format!(
                "{what} of {n} bytes at byte {} runs past the end of a {}-byte record",
                self.at,
                self.body.len()
            )),
        }
    }

    fn u32(&mut self, what: &str) -> Result<usize, String> {
        let start = self.at;
        self.skip(4, what)?;
        let bytes: [u8; 4] = self.body[start..self.at]
            .try_into()
            .map_err(|_| what.to_owned())?;
        usize::try_from(u32::from_le_bytes(bytes)).map_err(|_| what.to_owned())
    }

    /// A string or byte array: its u32 length, then that many bytes.
    fn sized(&mut self, what: &str) -> Result<(), String> {
        let n = self.u32(what)?;
        self.skip(n, what)
    }

    /// A map of strings: its u32 length in bytes, then key and value strings filling it.
    fn string_map(&mut self, what: &str) -> Result<(), String> {
        let n = self.u32(what)?;
        let start = self.at;
        self.skip(n, what)?;
        let mut entries = Fields {
            body: &self.body[start..self.at],
            at: 0,
        };
        while entries.at < entries.body.len() {
            entries.sized("a map key")?;
            entries.sized("a map value")?;
        }
        Ok(())
    }
}

/// Whether cnnslam parses records of `opcode` (the others are skipped unparsed).
#[must_use]
pub fn wanted(opcode: u8) -> bool {
    matches!(opcode, op::SCHEMA | op::CHANNEL | op::MESSAGE)
}

/// Checks that every length field of a schema or channel record fits in `body`.
///
/// # Errors
/// The first field that does not, with its size and place.
pub fn check(opcode: u8, body: &[u8]) -> Result<(), String> {
    let mut f = Fields { body, at: 0 };
    match opcode {
        op::SCHEMA => {
            f.skip(2, "the schema id")?;
            f.sized("the schema name")?;
            f.sized("the schema encoding")?;
            f.sized("the schema data")
        }
        op::CHANNEL => {
            f.skip(4, "the channel and schema ids")?;
            f.sized("the topic")?;
            f.sized("the message encoding")?;
            f.string_map("the channel metadata")
        }
        op::HEADER => {
            f.sized("the profile")?;
            f.sized("the library")
        }
        op::CHUNK_INDEX => {
            f.skip(32, "the chunk's times and place")?;
            f.sized("the message index offsets")?;
            f.skip(8, "the message index length")?;
            f.sized("the compression")
        }
        op::ATTACHMENT_INDEX => {
            f.skip(40, "the attachment's place, times and size")?;
            f.sized("the attachment name")?;
            f.sized("the media type")
        }
        op::METADATA_INDEX => {
            f.skip(16, "the metadata's place")?;
            f.sized("the metadata name")
        }
        op::METADATA => {
            f.sized("the metadata name")?;
            f.string_map("the metadata")
        }
        // No strings: maps and lists of numbers are read entry by entry.
        _ => Ok(()),
    }
}

/// Whether the header and every record of the summary section (between the footer's
/// `summary_start` and the footer) have length fields that fit, so that the `mcap` crate's
/// summary reader may parse them. Reads at most the file's own bytes.
pub fn summary_is_sound(file: &mut (impl std::io::Read + std::io::Seek), size: u64) -> bool {
    use std::io::SeekFrom;
    // magic (8), header record, …, footer record (1 + 8 + 20), magic (8).
    const FOOTER: u64 = 1 + 8 + 20 + 8;
    let mut record = |at: u64, end: u64| -> Option<(u8, Vec<u8>, u64)> {
        file.seek(SeekFrom::Start(at)).ok()?;
        let mut head = [0u8; 9];
        file.read_exact(&mut head).ok()?;
        let length = u64::from_le_bytes(head[1..9].try_into().ok()?);
        let next = at.checked_add(9)?.checked_add(length)?;
        if next > end {
            return None;
        }
        let mut body = vec![0u8; usize::try_from(length).ok()?];
        file.read_exact(&mut body).ok()?;
        Some((head[0], body, next))
    };
    let Some(footer_at) = size.checked_sub(FOOTER) else {
        return false;
    };
    let header_ok = record(8, footer_at)
        .is_some_and(|(opcode, body, _)| opcode == op::HEADER && check(op::HEADER, &body).is_ok());
    let Some((op::FOOTER, footer, _)) = record(footer_at, size) else {
        return false;
    };
    let Some(start) = footer
        .get(..8)
        .and_then(|b| b.try_into().ok())
        .map(u64::from_le_bytes)
    else {
        return false;
    };
    if !header_ok || start == 0 || start > footer_at {
        return header_ok && start == 0;
    }
    let mut at = start;
    while at < footer_at {
        let Some((opcode, body, next)) = record(at, footer_at) else {
            return false;
        };
        if check(opcode, &body).is_err() {
            return false;
        }
        at = next;
    }
    true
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
    use super::*;

    fn string(s: &str) -> Vec<u8> {
        [
            (s.len() as u32).to_le_bytes().to_vec(),
            s.as_bytes().to_vec(),
        ]
        .concat()
    }

    fn channel(metadata: &[u8]) -> Vec<u8> {
        [
            vec![1, 0, 2, 0],
            string("/cam"),
            string("cdr"),
            (metadata.len() as u32).to_le_bytes().to_vec(),
            metadata.to_vec(),
        ]
        .concat()
    }

    #[test]
    fn well_formed_records_pass() {
        let schema = [
            vec![1, 0],
            string("sensor_msgs/msg/Image"),
            string("ros2msg"),
            string(""),
        ]
        .concat();
        check(op::SCHEMA, &schema).expect("schema");
        check(op::CHANNEL, &channel(&[string("k"), string("v")].concat())).expect("channel");
        check(op::CHANNEL, &channel(&[])).expect("no metadata");
    }

    #[test]
    fn a_length_past_the_end_is_refused_before_anything_is_reserved() {
        let mut schema = [vec![1, 0], string("name"), string("ros2msg"), string("")].concat();
        schema[2..6].copy_from_slice(&u32::MAX.to_le_bytes());
        let e = check(op::SCHEMA, &schema).expect_err("too long");
        assert!(e.contains("the schema name of 4294967295 bytes"), "{e}");
        let mut bad = [string("k"), string("v")].concat();
        bad[5..9].copy_from_slice(&(1u32 << 31).to_le_bytes());
        let e = check(op::CHANNEL, &channel(&bad)).expect_err("metadata");
        assert!(e.contains("a map value"), "{e}");
    }
}
