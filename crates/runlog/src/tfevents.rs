//! TensorBoard event files (`events.out.tfevents.<secs>.<host>.<pid>.0`) with scalar summaries,
//! so TensorBoard and W&B's TensorBoard sync read a run as it trains.
//!
//! Format (TensorFlow's TFRecord framing of `Event` protocol buffers): each record is
//! `u64 length | u32 masked crc32c(length bytes) | data | u32 masked crc32c(data)`, little
//! endian, with `masked(c) = ((c >> 15) | (c << 17)) + 0xa282ead8`. The first event carries
//! `file_version = "brain.Event:2"`; the others `wall_time` (field 1, double), `step` (2,
//! varint) and `summary` (5) holding one `Summary.Value` (field 1) per scalar: `tag` (1,
//! string) and `simple_value` (2, float). Fields with proto3 default values are left out.

use std::fs::File;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// CRC-32C (Castagnoli, reflected polynomial 0x82F63B78) lookup table.
const CRC_TABLE: [u32; 256] = {
    let mut t = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 { 0x82F6_3B78 ^ (c >> 1) } else { c >> 1 };
            k += 1;
        }
        t[i] = c;
        i += 1;
    }
    t
};

/// CRC-32C of `data`.
pub fn crc32c(data: &[u8]) -> u32 {
    !data.iter().fold(!0u32, |c, &b| CRC_TABLE[((c ^ b as u32) & 0xff) as usize] ^ (c >> 8))
}

fn masked_crc(data: &[u8]) -> u32 {
    let c = crc32c(data);
    c.rotate_right(15).wrapping_add(0xa282_ead8)
}

/// One TFRecord: framing and checksums around `data`.
pub fn record(data: &[u8]) -> Vec<u8> {
    let len = (data.len() as u64).to_le_bytes();
    let mut r = Vec::with_capacity(data.len() + 16);
    r.extend_from_slice(&len);
    r.extend_from_slice(&masked_crc(&len).to_le_bytes());
    r.extend_from_slice(data);
    r.extend_from_slice(&masked_crc(data).to_le_bytes());
    r
}

fn varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn bytes_field(out: &mut Vec<u8>, field: u32, bytes: &[u8]) {
    varint(out, u64::from(field << 3 | 2));
    varint(out, bytes.len() as u64);
    out.extend_from_slice(bytes);
}

/// An `Event` proto: wall time [s since the Unix epoch], step, and either the file version or
/// scalar values.
pub fn event(wall_time: f64, step: i64, file_version: Option<&str>, scalars: &[(&str, f32)]) -> Vec<u8> {
    let mut e = Vec::new();
    if wall_time != 0.0 {
        e.push(0x09);
        e.extend_from_slice(&wall_time.to_le_bytes());
    }
    if step != 0 {
        e.push(0x10);
        varint(&mut e, step as u64);
    }
    if let Some(v) = file_version {
        bytes_field(&mut e, 3, v.as_bytes());
    }
    if !scalars.is_empty() {
        let mut summary = Vec::new();
        for (tag, value) in scalars {
            let mut v = Vec::new();
            bytes_field(&mut v, 1, tag.as_bytes());
            v.push(0x15);
            v.extend_from_slice(&value.to_le_bytes());
            bytes_field(&mut summary, 1, &v);
        }
        bytes_field(&mut e, 5, &summary);
    }
    e
}

/// Seconds since the Unix epoch.
pub fn now() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

fn hostname() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: `gethostname` writes at most `buf.len()` bytes into a buffer this function owns.
    let ok = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) } == 0;
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    if ok && end > 0 { String::from_utf8_lossy(&buf[..end]).into_owned() } else { "localhost".into() }
}

/// An open event file; every write is flushed, so a reader sees whole records.
#[derive(Debug)]
pub struct EventWriter {
    file: File,
    path: PathBuf,
}

impl EventWriter {
    /// Creates a new event file in `dir` (named as TensorBoard's own writer names them) and
    /// writes the file-version event.
    pub fn create(dir: &Path) -> io::Result<EventWriter> {
        let t = now();
        let path = dir.join(format!("events.out.tfevents.{:010}.{}.{}.0", t as u64, hostname(), std::process::id()));
        let file = std::fs::OpenOptions::new().write(true).create_new(true).open(&path)?;
        let mut w = EventWriter { file, path };
        w.write(&event(t, 0, Some("brain.Event:2"), &[]))?;
        Ok(w)
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes the finite `scalars` at `step`, stamped with the current time.
    pub fn scalars(&mut self, step: u64, scalars: &[(&str, f64)]) -> io::Result<()> {
        let values: Vec<(&str, f32)> = scalars.iter().filter(|(_, v)| v.is_finite()).map(|(k, v)| (*k, *v as f32)).collect();
        if values.is_empty() {
            return Ok(());
        }
        self.write(&event(now(), step as i64, None, &values))
    }

    fn write(&mut self, data: &[u8]) -> io::Result<()> {
        self.file.write_all(&record(data))?;
        self.file.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32c_matches_the_castagnoli_check_value() {
        // RFC 3720 (iSCSI), appendix B.4: CRC-32C of "123456789".
        assert_eq!(crc32c(b"123456789"), 0xE306_9283);
    }

    /// Bytes written by tensorboard 2.22.0's own `RecordWriter` and `event_pb2` for: the
    /// file-version event at wall time 1.5; `a/b` = 0.25 at step 3, wall time 2.0; `loss` = −1
    /// at step 10, wall time 3.0.
    #[test]
    fn records_equal_tensorboards_own_writer_byte_for_byte() {
        let golden = "1800000000000000a37f4b2209000000000000f83f1a0d627261696e2e4576656e743a322a28646c\
                      19000000000000008bf1082809000000000000004010032a0c0a0a0a03612f62150000803ed79a37fa\
                      1a00000000000000129bd82d090000000000000840100a2a0d0a0b0a046c6f737315000080bf2c55c645";
        let mut ours = record(&event(1.5, 0, Some("brain.Event:2"), &[]));
        ours.extend(record(&event(2.0, 3, None, &[("a/b", 0.25)])));
        ours.extend(record(&event(3.0, 10, None, &[("loss", -1.0)])));
        let hex: String = ours.iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(hex, golden);
    }
}
