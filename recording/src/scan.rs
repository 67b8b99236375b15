//! The messages of an MCAP file held in memory, chunks unpacked, with a bound on every record's
//! length: a damaged length field (bits flipped on disk, a file from elsewhere) is an error
//! ([`mcap::McapError::RecordTooLarge`]), not an allocation of its petabytes.
//!
//! Why not `mcap::MessageStream` or `mcap::read::ChunkFlattener` (0.26): they read with no
//! record length limit, so a corrupt length of a record inside a compressed chunk reaches
//! `Vec::resize` as it is, and the process dies of "capacity overflow" or "memory allocation of
//! … bytes failed" (an abort, not an error a caller could report). This is their loop over the
//! crate's sans-io `MessageReader`, with the limit set. `mcap::read::LinearReader` (top-level
//! records only) already bounds records by the file's length.

use mcap::sans_io::{LinearReaderOptions, MessageReadEvent, MessageReader};
use mcap::{McapResult, Message};

/// The least bound on a record's length, bytes. A record inside a compressed chunk may be longer
/// than the whole file; 64 MiB holds any message a dujd recording or a pose track's bag has
/// beside it (a camera image, a point cloud), and is what a damaged length may cost at most.
pub const RECORD_LENGTH_FLOOR: usize = 64 << 20;

/// The bound on a record's length in a file of `file_len` bytes: the file's length, at least
/// [`RECORD_LENGTH_FLOOR`].
pub fn record_length_limit(file_len: usize) -> usize {
    file_len.max(RECORD_LENGTH_FLOOR)
}

/// How to read.
#[derive(Debug, Clone, Copy, Default)]
pub struct ScanOptions {
    /// Read a file that does not end in MCAP's end magic (cut short) up to where it ends, and
    /// stop at the data end record.
    pub ignore_end_magic: bool,
    /// Check each chunk's CRC against its data before taking any of its messages
    /// ([`mcap::McapError::BadChunkCrc`]).
    pub validate_chunk_crcs: bool,
}

/// The file's messages in file order, each linked to its channel and schema (checked as
/// `mcap::MessageStream` checks them); nothing after the first error.
pub struct Messages<'a> {
    rest: &'a [u8],
    reader: MessageReader,
}

impl std::fmt::Debug for Messages<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Messages").field("unread", &self.rest.len()).finish_non_exhaustive()
    }
}

impl<'a> Messages<'a> {
    /// The messages of `file` (the whole file, from its start magic).
    pub fn new(file: &'a [u8], options: ScanOptions) -> Self {
        let reader = MessageReader::new_with_options(
            LinearReaderOptions::default()
                .with_skip_end_magic(options.ignore_end_magic)
                // Before any of the chunk's messages (validated as they stream, a damaged
                // chunk's messages came out before its error).
                .with_prevalidate_chunk_crcs(options.validate_chunk_crcs)
                .with_record_length_limit(record_length_limit(file.len())),
        );
        Self { rest: file, reader }
    }
}

impl Iterator for Messages<'_> {
    type Item = McapResult<Message<'static>>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            match self.reader.next_event()? {
                Ok(MessageReadEvent::ReadRequest(wanted)) => {
                    let n = wanted.min(self.rest.len());
                    self.reader.insert(n).copy_from_slice(&self.rest[..n]);
                    self.reader.notify_read(n);
                    self.rest = &self.rest[n..];
                }
                Ok(MessageReadEvent::Message(message)) => return Some(Ok(message)),
                Err(e) => return Some(Err(e)),
            }
        }
    }
}
