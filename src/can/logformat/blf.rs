//! Reading Vector BLF logs (binary logging format), as python-can's
//! `BLFWriter` writes them and its `BLFReader` reads them. There is no public
//! specification; the layout below is the one python-can and T. Lorenz'
//! `vector_blf` use.
//!
//! A 144-byte file header (`LOGG`, sizes, start time as a Windows
//! SYSTEMTIME), then objects (`LOBJ`, header size, header version, object
//! size, object type). Log containers (type 10) hold more objects, zlib
//! compressed (method 2) or stored (method 0), usually 128 KiB unpacked; an
//! object may continue in the next container. Objects are padded to a
//! multiple of 4 (python-can pads by `size % 4`, which is why the next
//! signature is searched within 8 bytes). Read are CAN_MESSAGE (1),
//! CAN_MESSAGE2 (86), CAN_ERROR_EXT (73), CAN_FD_MESSAGE (100) and
//! CAN_FD_MESSAGE_64 (101); other objects are counted and skipped.
//!
//! Every length read from the file is checked against a bound before
//! anything is allocated or read for it ([`MAX_OBJECT_BYTES`],
//! [`MAX_UNPACKED_BYTES`], [`MAX_INNER_OBJECT_BYTES`]); a bad object is a
//! [`BlfError`] with its byte offset, counted, and the reader searches for the
//! next object signature. Nothing here panics.

use std::io::{self, Read};

use flate2::read::ZlibDecoder;

use super::calendar::days_from_civil;
use super::error::{BlfError, LogError, Position};
use super::source::ChannelNames;
use crate::can::candump::LogRecord;
use crate::can::frame::{CanFrame, CanId, Timestamp, MAX_CLASSIC_LEN, MAX_FD_LEN};

/// Largest file header accepted (python-can and CANoe write 144 bytes).
pub const MAX_FILE_HEADER_BYTES: u32 = 4096;
/// Largest top-level object (a container, compressed) read into memory.
pub const MAX_OBJECT_BYTES: u32 = 16 << 20;
/// Largest unpacked container (python-can and CANoe write 128 KiB).
pub const MAX_UNPACKED_BYTES: usize = 16 << 20;
/// Largest object inside a container (CAN objects are under 200 bytes;
/// markers and texts can be longer).
pub const MAX_INNER_OBJECT_BYTES: u32 = 1 << 20;

const FILE_SIGNATURE: &[u8; 4] = b"LOGG";
const OBJECT_SIGNATURE: &[u8; 4] = b"LOBJ";
const MIN_FILE_HEADER_BYTES: u32 = 72;
const BASE_HEADER_BYTES: usize = 16;
const CONTAINER_HEADER_BYTES: usize = 16;
/// Offset of the start time (SYSTEMTIME, 8 × u16) in the file header.
const START_TIME_OFFSET: usize = 40;

const LOG_CONTAINER: u32 = 10;
const CAN_MESSAGE: u32 = 1;
const CAN_ERROR_EXT: u32 = 73;
const CAN_MESSAGE2: u32 = 86;
const CAN_FD_MESSAGE: u32 = 100;
const CAN_FD_MESSAGE_64: u32 = 101;

const NO_COMPRESSION: u16 = 0;
const ZLIB_DEFLATE: u16 = 2;

const CAN_MSG_EXT: u32 = 0x8000_0000;
const CAN_ID_MASK: u32 = 0x1FFF_FFFF;
const REMOTE_FLAG: u8 = 0x80;
const TIME_TEN_MICS: u32 = 1;

/// Iterates over the CAN frames of a BLF log.
#[derive(Debug)]
pub struct BlfReader<R: Read> {
    input: R,
    names: ChannelNames,
    /// Bytes of the file consumed so far.
    offset: u64,
    start: Option<Timestamp>,
    /// Unpacked object bytes not yet parsed (an object may span containers).
    pending: Vec<u8>,
    pending_pos: usize,
    /// File offset of the container the pending bytes came from.
    container_offset: u64,
    body: Vec<u8>,
    malformed: usize,
    other_objects: usize,
    finished: bool,
}

impl<R: Read> BlfReader<R> {
    pub fn new(input: R, names: ChannelNames) -> Self {
        Self {
            input,
            names,
            offset: 0,
            start: None,
            pending: Vec::new(),
            pending_pos: 0,
            container_offset: 0,
            body: Vec::new(),
            malformed: 0,
            other_objects: 0,
            finished: false,
        }
    }

    /// Bad headers, objects and containers, so far.
    pub fn malformed_count(&self) -> usize {
        self.malformed
    }

    /// Objects that are not CAN frames (markers, texts, ...), skipped.
    pub fn other_object_count(&self) -> usize {
        self.other_objects
    }

    fn error(&mut self, offset: u64, kind: BlfError) -> LogError {
        self.malformed += 1;
        LogError::Blf {
            position: Position::Byte(offset),
            kind,
        }
    }

    fn io_error(&mut self, e: &io::Error) -> LogError {
        self.finished = true;
        LogError::Io {
            position: Position::Byte(self.offset),
            kind: e.kind(),
        }
    }

    /// Reads up to `len` bytes into `self.body`; fewer only at the end of the file.
    fn read_body(&mut self, len: u64) -> io::Result<()> {
        self.body.clear();
        let read = (&mut self.input).take(len).read_to_end(&mut self.body)?;
        self.offset += read as u64;
        Ok(())
    }

    fn read_file_header(&mut self) -> Result<(), LogError> {
        self.read_body(8).map_err(|e| self.io_error(&e))?;
        if self.body.get(..4) != Some(FILE_SIGNATURE.as_slice()) {
            self.finished = true;
            return Err(self.error(0, BlfError::NotBlf));
        }
        let size = le_u32(&self.body, 4).unwrap_or(0);
        if !(MIN_FILE_HEADER_BYTES..=MAX_FILE_HEADER_BYTES).contains(&size) {
            self.finished = true;
            return Err(self.error(4, BlfError::BadFileHeaderSize(size)));
        }
        let mut header = std::mem::take(&mut self.body);
        self.read_body(u64::from(size) - 8)
            .map_err(|e| self.io_error(&e))?;
        header.extend_from_slice(&self.body);
        if header.len() < size as usize {
            self.finished = true;
            return Err(self.error(self.offset, BlfError::Truncated));
        }
        self.start = Some(system_time(&header, START_TIME_OFFSET));
        Ok(())
    }

    /// Reads the next top-level object; containers are unpacked into
    /// `pending`. `Ok(false)` at the end of the file.
    fn read_object(&mut self) -> Result<bool, LogError> {
        let object_offset = self.offset;
        self.read_body(BASE_HEADER_BYTES as u64)
            .map_err(|e| self.io_error(&e))?;
        match self.body.len() {
            0 => return Ok(false),
            n if n < BASE_HEADER_BYTES => {
                self.finished = true;
                return Err(self.error(object_offset, BlfError::TrailingBytes(n)));
            }
            _ => {}
        }
        if self.body.get(..4) != Some(OBJECT_SIGNATURE.as_slice()) {
            // Without a signature there is no telling where the next object is.
            self.finished = true;
            return Err(self.error(object_offset, BlfError::MissingObjectSignature));
        }
        let size = le_u32(&self.body, 8).unwrap_or(0);
        let kind = le_u32(&self.body, 12).unwrap_or(0);
        let min = (BASE_HEADER_BYTES + CONTAINER_HEADER_BYTES) as u32;
        if !(min..=MAX_OBJECT_BYTES).contains(&size) && kind == LOG_CONTAINER
            || !(BASE_HEADER_BYTES as u32..=MAX_OBJECT_BYTES).contains(&size)
        {
            self.finished = true;
            let max = MAX_OBJECT_BYTES;
            return Err(self.error(object_offset, BlfError::BadObjectSize { size, min, max }));
        }
        let header = std::mem::take(&mut self.body);
        let body_len = u64::from(size) - BASE_HEADER_BYTES as u64;
        self.read_body(body_len).map_err(|e| self.io_error(&e))?;
        if (self.body.len() as u64) < body_len {
            self.finished = true;
            return Err(self.error(object_offset, BlfError::Truncated));
        }
        // Padding after the object (python-can: `size % 4` bytes).
        let body = std::mem::take(&mut self.body);
        self.read_body(u64::from(size % 4))
            .map_err(|e| self.io_error(&e))?;
        self.body = body;

        self.compact_pending();
        self.container_offset = object_offset;
        if kind == LOG_CONTAINER {
            self.unpack_container(object_offset)?;
        } else {
            // An object outside containers (uncompressed files).
            self.pending.extend_from_slice(&header);
            self.pending.extend_from_slice(&self.body);
        }
        Ok(true)
    }

    fn unpack_container(&mut self, object_offset: u64) -> Result<(), LogError> {
        let method = le_u16(&self.body, 0).unwrap_or(u16::MAX);
        let data = self.body.get(CONTAINER_HEADER_BYTES..).unwrap_or_default();
        match method {
            NO_COMPRESSION => {
                if data.len() > MAX_UNPACKED_BYTES {
                    let max = MAX_UNPACKED_BYTES;
                    return Err(self.error(object_offset, BlfError::ContainerTooLarge { max }));
                }
                self.pending.extend_from_slice(data);
                Ok(())
            }
            ZLIB_DEFLATE => {
                let before = self.pending.len();
                let limit = MAX_UNPACKED_BYTES as u64 + 1;
                let unpacked = ZlibDecoder::new(data)
                    .take(limit)
                    .read_to_end(&mut self.pending);
                match unpacked {
                    Ok(n) if n > MAX_UNPACKED_BYTES => {
                        self.pending.truncate(before);
                        let max = MAX_UNPACKED_BYTES;
                        Err(self.error(object_offset, BlfError::ContainerTooLarge { max }))
                    }
                    Ok(_) => Ok(()),
                    Err(_) => {
                        self.pending.truncate(before);
                        Err(self.error(object_offset, BlfError::BadZlib))
                    }
                }
            }
            other => Err(self.error(object_offset, BlfError::UnknownCompression(other))),
        }
    }

    /// Drops the parsed part of `pending`.
    fn compact_pending(&mut self) {
        self.pending
            .drain(..self.pending_pos.min(self.pending.len()));
        self.pending_pos = 0;
    }

    /// The next CAN frame in `pending`; `None` when more bytes are needed.
    fn next_pending_frame(&mut self) -> Option<Result<LogRecord, LogError>> {
        loop {
            let pos = self.pending_pos;
            let available = self.pending.len().saturating_sub(pos);
            if available < BASE_HEADER_BYTES {
                return None;
            }
            let window = &self.pending[pos..(pos + 8 + 4).min(self.pending.len())];
            let Some(skip) = find(window, OBJECT_SIGNATURE).filter(|&i| i < 8) else {
                // Resynchronise on the next signature, keeping a partial one.
                let rest = &self.pending[pos..];
                self.pending_pos += find(rest, OBJECT_SIGNATURE)
                    .unwrap_or(rest.len().saturating_sub(3))
                    .max(1);
                let offset = self.container_offset;
                return Some(Err(self.error(offset, BlfError::MissingObjectSignature)));
            };
            let pos = pos + skip;
            self.pending_pos = pos;
            let object = &self.pending[pos..];
            if object.len() < BASE_HEADER_BYTES {
                return None;
            }
            let version = le_u16(object, 6).unwrap_or(0);
            let size = le_u32(object, 8).unwrap_or(0);
            let kind = le_u32(object, 12).unwrap_or(0);
            let header_len = match version {
                1 => 32,
                2 => 40,
                v => {
                    self.pending_pos += 4;
                    let offset = self.container_offset;
                    return Some(Err(self.error(offset, BlfError::UnknownHeaderVersion(v))));
                }
            };
            if !(header_len as u32..=MAX_INNER_OBJECT_BYTES).contains(&size) {
                self.pending_pos += 4;
                let offset = self.container_offset;
                let (min, max) = (header_len as u32, MAX_INNER_OBJECT_BYTES);
                return Some(Err(
                    self.error(offset, BlfError::BadObjectSize { size, min, max })
                ));
            }
            let size = size as usize;
            if object.len() < size {
                return None; // continues in the next container
            }
            self.pending_pos = pos + size;
            let object = &self.pending[pos..pos + size];
            let time = self.object_time(object);
            let payload = &object[header_len..];
            let parsed = match kind {
                CAN_MESSAGE | CAN_MESSAGE2 => can_message(payload),
                CAN_ERROR_EXT => can_error_ext(payload),
                CAN_FD_MESSAGE => can_fd_message(payload),
                CAN_FD_MESSAGE_64 => can_fd_message_64(payload, size, header_len),
                _ => {
                    self.other_objects += 1;
                    continue;
                }
            };
            let offset = self.container_offset;
            return Some(match parsed {
                Ok((channel, frame)) => Ok(LogRecord {
                    time,
                    iface: self.names.name(u32::from(channel)),
                    frame,
                }),
                Err(kind) => Err(self.error(offset, kind)),
            });
        }
    }

    /// The file's start time plus the object's offset from it.
    fn object_time(&self, object: &[u8]) -> Timestamp {
        let flags = le_u32(object, 16).unwrap_or(0);
        let ticks = u128::from(le_u64(object, 24).unwrap_or(0));
        let nanos = if flags == TIME_TEN_MICS {
            ticks * 10_000
        } else {
            ticks
        };
        let start = self.start.unwrap_or_default();
        let secs = i64::try_from(nanos / 1_000_000_000).unwrap_or(i64::MAX / 2);
        Timestamp::new(
            start.secs.saturating_add(secs),
            start.nanos + (nanos % 1_000_000_000) as u32,
        )
    }
}

impl<R: Read> Iterator for BlfReader<R> {
    type Item = Result<LogRecord, LogError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.start.is_none() && !self.finished {
            if let Err(e) = self.read_file_header() {
                return Some(Err(e));
            }
        }
        loop {
            if let Some(item) = self.next_pending_frame() {
                return Some(item);
            }
            if self.finished {
                return self.leftover_bytes();
            }
            match self.read_object() {
                Ok(true) => {}
                Ok(false) => {
                    self.finished = true;
                    return self.leftover_bytes();
                }
                Err(e) => return Some(Err(e)),
            }
        }
    }
}

impl<R: Read> BlfReader<R> {
    /// Once, at the end: unparsed bytes of a container (an object cut off).
    fn leftover_bytes(&mut self) -> Option<Result<LogRecord, LogError>> {
        let left = self.pending.len().saturating_sub(self.pending_pos);
        self.pending.clear();
        self.pending_pos = 0;
        // python-can pads the last object by up to 3 bytes; more is a cut object.
        if left > 3 {
            let offset = self.container_offset;
            return Some(Err(self.error(offset, BlfError::Truncated)));
        }
        None
    }
}

/// CAN_MESSAGE(2): channel u16, flags u8, dlc u8, id u32, data [u8; 8].
fn can_message(p: &[u8]) -> Result<(u16, CanFrame), BlfError> {
    let too_short = || BlfError::ObjectTooShort {
        kind: CAN_MESSAGE,
        size: p.len(),
    };
    let (channel, flags, dlc, id) = (
        le_u16(p, 0).ok_or_else(too_short)?,
        *p.get(2).ok_or_else(too_short)?,
        *p.get(3).ok_or_else(too_short)?,
        le_u32(p, 4).ok_or_else(too_short)?,
    );
    let data = p.get(8..16).ok_or_else(too_short)?;
    Ok((
        channel,
        classic_or_remote(id, flags & REMOTE_FLAG != 0, dlc, data)?,
    ))
}

/// CAN_ERROR_EXT: channel u16, length u16, flags u32, ecc u8, position u8,
/// dlc u8, pad, frame length u32, id u32, ext flags u16, pad 2, data [u8; 8].
fn can_error_ext(p: &[u8]) -> Result<(u16, CanFrame), BlfError> {
    let too_short = || BlfError::ObjectTooShort {
        kind: CAN_ERROR_EXT,
        size: p.len(),
    };
    let channel = le_u16(p, 0).ok_or_else(too_short)?;
    let dlc = usize::from(*p.get(10).ok_or_else(too_short)?);
    let id = le_u32(p, 16).ok_or_else(too_short)?;
    let data = p.get(24..32).ok_or_else(too_short)?;
    let frame = CanFrame::error(
        CanId::Extended(id & CAN_ID_MASK),
        &data[..dlc.min(MAX_CLASSIC_LEN)],
    )?;
    Ok((channel, frame))
}

/// CAN_FD_MESSAGE: channel u16, flags u8, dlc u8, id u32, frame length u32,
/// bit count u8, FD flags u8, valid bytes u8, pad 5, data [u8; 64].
fn can_fd_message(p: &[u8]) -> Result<(u16, CanFrame), BlfError> {
    let too_short = || BlfError::ObjectTooShort {
        kind: CAN_FD_MESSAGE,
        size: p.len(),
    };
    let channel = le_u16(p, 0).ok_or_else(too_short)?;
    let flags = *p.get(2).ok_or_else(too_short)?;
    let dlc = *p.get(3).ok_or_else(too_short)?;
    let id = le_u32(p, 4).ok_or_else(too_short)?;
    let fd_flags = *p.get(13).ok_or_else(too_short)?;
    let valid = usize::from(*p.get(14).ok_or_else(too_short)?).min(MAX_FD_LEN);
    let data = p.get(20..84).ok_or_else(too_short)?;
    let remote = flags & REMOTE_FLAG != 0;
    if fd_flags & 0x1 == 0 {
        return Ok((channel, classic_or_remote(id, remote, dlc, &data[..8])?));
    }
    let can_flags = u8::from(fd_flags & 0x2 != 0) | (u8::from(fd_flags & 0x4 != 0) << 1);
    Ok((
        channel,
        CanFrame::fd(can_id(id)?, &data[..valid], can_flags)?,
    ))
}

/// CAN_FD_MESSAGE_64: channel u8, dlc u8, valid bytes u8, tx count u8, id u32,
/// frame length u32, flags u32, 4 × u32 bit timing, bit count u16, direction
/// u8, ext data offset u8, crc u32; then the data.
fn can_fd_message_64(
    p: &[u8],
    object_size: usize,
    header_len: usize,
) -> Result<(u16, CanFrame), BlfError> {
    const FIXED: usize = 40;
    let too_short = || BlfError::ObjectTooShort {
        kind: CAN_FD_MESSAGE_64,
        size: p.len(),
    };
    let channel = u16::from(*p.first().ok_or_else(too_short)?);
    let dlc = *p.get(1).ok_or_else(too_short)?;
    let valid = usize::from(*p.get(2).ok_or_else(too_short)?).min(MAX_FD_LEN);
    let id = le_u32(p, 4).ok_or_else(too_short)?;
    let fd_flags = le_u32(p, 12).ok_or_else(too_short)?;
    let ext_offset = usize::from(*p.get(35).ok_or_else(too_short)?);
    let end = if ext_offset == 0 {
        object_size
    } else {
        ext_offset
    };
    // As python-can (issue 1905): fewer bytes than `valid` are zero-padded.
    let stored = valid.min(end.saturating_sub(header_len + FIXED));
    let mut data = [0u8; MAX_FD_LEN];
    let bytes = p.get(FIXED..FIXED + stored).ok_or_else(too_short)?;
    data[..stored].copy_from_slice(bytes);
    let remote = fd_flags & 0x0010 != 0;
    if fd_flags & 0x1000 == 0 {
        return Ok((channel, classic_or_remote(id, remote, dlc, &data[..8])?));
    }
    let can_flags = u8::from(fd_flags & 0x2000 != 0) | (u8::from(fd_flags & 0x4000 != 0) << 1);
    Ok((
        channel,
        CanFrame::fd(can_id(id)?, &data[..valid], can_flags)?,
    ))
}

fn classic_or_remote(id: u32, remote: bool, dlc: u8, data: &[u8]) -> Result<CanFrame, BlfError> {
    let id = can_id(id)?;
    if remote {
        return Ok(CanFrame::remote(id, dlc)?);
    }
    let len = usize::from(dlc).min(MAX_CLASSIC_LEN).min(data.len());
    Ok(CanFrame::classic(id, &data[..len])?)
}

/// The id of a BLF object: bit 31 marks extended ids.
fn can_id(raw: u32) -> Result<CanId, BlfError> {
    let id = if raw & CAN_MSG_EXT != 0 {
        CanId::extended(raw & CAN_ID_MASK)
    } else {
        u16::try_from(raw).ok().and_then(CanId::standard)
    };
    id.ok_or(BlfError::IdOutOfRange(raw))
}

/// A SYSTEMTIME (year, month, weekday, day, hour, minute, second, ms) as
/// Unix time, taken as UTC like python-can does; zero when unset or invalid.
fn system_time(header: &[u8], at: usize) -> Timestamp {
    let field = |i: usize| le_u16(header, at + 2 * i).unwrap_or(0);
    let (year, month, day) = (field(0), field(1), field(3));
    let (hour, minute, second, millis) = (field(4), field(5), field(6), field(7));
    let valid = (1970..=9999).contains(&year)
        && (1..=12).contains(&month)
        && (1..=31).contains(&day)
        && hour < 24
        && minute < 60
        && second < 61
        && millis < 1000;
    if !valid {
        return Timestamp::default();
    }
    let days = days_from_civil(i64::from(year), u32::from(month), u32::from(day));
    let secs = days * 86_400 + i64::from(hour) * 3600 + i64::from(minute) * 60 + i64::from(second);
    Timestamp::new(secs, u32::from(millis) * 1_000_000)
}

fn find(haystack: &[u8], needle: &[u8]) -> Option<usize> {
    haystack.windows(needle.len()).position(|w| w == needle)
}

fn le_u16(bytes: &[u8], at: usize) -> Option<u16> {
    Some(u16::from_le_bytes(bytes.get(at..at + 2)?.try_into().ok()?))
}

fn le_u32(bytes: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(bytes.get(at..at + 4)?.try_into().ok()?))
}

fn le_u64(bytes: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(bytes.get(at..at + 8)?.try_into().ok()?))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::can::frame::FrameKind;
    use flate2::write::ZlibEncoder;
    use std::io::Write as _;

    /// A BLF object with a v1 header (nanosecond time).
    fn object(kind: u32, nanos: u64, payload: &[u8]) -> Vec<u8> {
        let size = 32 + payload.len();
        let mut o = Vec::new();
        o.extend_from_slice(OBJECT_SIGNATURE);
        o.extend_from_slice(&32u16.to_le_bytes());
        o.extend_from_slice(&1u16.to_le_bytes());
        o.extend_from_slice(&(size as u32).to_le_bytes());
        o.extend_from_slice(&kind.to_le_bytes());
        o.extend_from_slice(&2u32.to_le_bytes()); // TIME_ONE_NANS
        o.extend_from_slice(&[0; 4]);
        o.extend_from_slice(&nanos.to_le_bytes());
        o.extend_from_slice(payload);
        o.resize(o.len() + payload.len() % 4, 0); // python-can's padding
        o
    }

    fn can_message(channel: u16, flags: u8, dlc: u8, id: u32, data: [u8; 8]) -> Vec<u8> {
        let mut p = channel.to_le_bytes().to_vec();
        p.extend_from_slice(&[flags, dlc]);
        p.extend_from_slice(&id.to_le_bytes());
        p.extend_from_slice(&data);
        p
    }

    /// A file as python-can writes it: header, one zlib container.
    fn file(objects: &[Vec<u8>]) -> Vec<u8> {
        let inner: Vec<u8> = objects.concat();
        let mut zlib = ZlibEncoder::new(Vec::new(), flate2::Compression::default());
        zlib.write_all(&inner).unwrap();
        let packed = zlib.finish().unwrap();
        let mut f = Vec::new();
        f.extend_from_slice(FILE_SIGNATURE);
        f.extend_from_slice(&144u32.to_le_bytes());
        f.resize(START_TIME_OFFSET, 0);
        for v in [2023u16, 11, 2, 14, 23, 24, 10, 8] {
            f.extend_from_slice(&v.to_le_bytes());
        }
        f.resize(144, 0);
        let size = (32 + packed.len()) as u32;
        f.extend_from_slice(OBJECT_SIGNATURE);
        f.extend_from_slice(&16u16.to_le_bytes());
        f.extend_from_slice(&1u16.to_le_bytes());
        f.extend_from_slice(&size.to_le_bytes());
        f.extend_from_slice(&LOG_CONTAINER.to_le_bytes());
        f.extend_from_slice(&ZLIB_DEFLATE.to_le_bytes());
        f.extend_from_slice(&[0; 6]);
        f.extend_from_slice(&(inner.len() as u32).to_le_bytes());
        f.extend_from_slice(&[0; 4]);
        f.extend_from_slice(&packed);
        f.resize(f.len() + (size % 4) as usize, 0);
        f
    }

    fn sample() -> Vec<u8> {
        file(&[
            object(
                CAN_MESSAGE,
                813_000,
                &can_message(1, 0, 3, 0x100, [1, 2, 3, 0, 0, 0, 0, 0]),
            ),
            object(
                CAN_MESSAGE2,
                900_000,
                &can_message(2, REMOTE_FLAG, 4, 0x8000_1234, [0; 8]),
            ),
            object(96, 950_000, &[0; 40]), // a global marker: skipped
            object(CAN_MESSAGE, 1_000_000, &can_message(1, 0, 8, 0x7FF, [9; 8])),
        ])
    }

    fn read(bytes: &[u8]) -> (Vec<Result<LogRecord, LogError>>, usize) {
        let mut reader = BlfReader::new(bytes, ChannelNames::Numbered);
        let items: Vec<_> = reader.by_ref().take(10_000).collect();
        (items, reader.malformed_count())
    }

    #[test]
    fn frames_of_a_python_can_like_file_are_read() {
        let (items, malformed) = read(&sample());
        assert_eq!(malformed, 0);
        let records: Vec<LogRecord> = items.into_iter().map(Result::unwrap).collect();
        assert_eq!(records.len(), 3);
        assert_eq!(records[0].time, Timestamp::new(1_700_004_250, 8_813_000));
        assert_eq!(records[0].iface, "can0");
        assert_eq!(records[0].frame.data(), &[1, 2, 3]);
        assert_eq!(records[1].iface, "can1");
        assert_eq!(records[1].frame.id(), CanId::Extended(0x1234));
        assert_eq!(records[1].frame.kind(), FrameKind::Remote { dlc: 4 });
        assert_eq!(records[2].frame.id(), CanId::Standard(0x7FF));
    }

    #[test]
    fn every_cut_and_every_flipped_byte_is_an_error_value_never_a_panic() {
        let good = sample();
        for len in 0..good.len() {
            let (items, malformed) = read(&good[..len]);
            let frames = items.iter().filter(|i| i.is_ok()).count();
            assert!(frames <= 3, "cut at {len}");
            // Cut right after the file header: an empty log, not an error.
            assert!(
                malformed > 0 || len == 144 || frames == 3,
                "cut at {len}: no error"
            );
        }
        for at in 0..good.len() {
            for mask in [0x01, 0x80, 0xFF] {
                let mut bad = good.clone();
                bad[at] ^= mask;
                let (items, _) = read(&bad);
                assert!(items.len() < 10_000, "flip at {at}: runaway");
            }
        }
    }

    #[test]
    fn lengths_from_the_file_are_bounded_before_use() {
        let mut huge = sample();
        huge[144 + 8..144 + 12].copy_from_slice(&u32::MAX.to_le_bytes());
        let (items, malformed) = read(&huge);
        assert_eq!(malformed, 1);
        assert!(matches!(
            items[0],
            Err(LogError::Blf {
                kind: BlfError::BadObjectSize { size: u32::MAX, .. },
                ..
            })
        ));
        let mut header = sample();
        header[4..8].copy_from_slice(&u32::MAX.to_le_bytes());
        let (items, _) = read(&header);
        assert!(matches!(
            items[0],
            Err(LogError::Blf {
                kind: BlfError::BadFileHeaderSize(u32::MAX),
                ..
            })
        ));
    }
}
