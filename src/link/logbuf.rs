//! A read-ahead byte window over any `Read`, shared by the self-describing flight-log readers
//! (DataFlash, ULog): it keeps at least the bytes a parser asks for in memory, counts what was
//! read, remembers the absolute file offset of the window, and keeps the I/O error that ended
//! reading (anything but end-of-file) instead of panicking or looping.

use std::io::{self, Read};

/// Read granularity, bytes.
const CHUNK: usize = 1 << 16;

#[derive(Debug)]
pub struct LogBuf<R> {
    src: R,
    buf: Vec<u8>,
    pos: usize,
    /// Absolute offset of `buf[0]` in the source.
    base: u64,
    eof: bool,
    bytes: u64,
    io_error: Option<io::Error>,
}

impl<R: Read> LogBuf<R> {
    pub fn new(src: R) -> Self {
        Self {
            src,
            buf: Vec::with_capacity(2 * CHUNK),
            pos: 0,
            base: 0,
            eof: false,
            bytes: 0,
            io_error: None,
        }
    }

    /// Make at least `want` bytes available from the current position, unless the source ends
    /// first; returns how many are available.
    pub fn fill(&mut self, want: usize) -> usize {
        if self.pos > CHUNK {
            self.buf.drain(..self.pos);
            self.base += self.pos as u64;
            self.pos = 0;
        }
        while !self.eof && self.buf.len() - self.pos < want {
            let old = self.buf.len();
            self.buf.resize(old + CHUNK.max(want), 0);
            match self.src.read(&mut self.buf[old..]) {
                Ok(0) => {
                    self.buf.truncate(old);
                    self.eof = true;
                }
                Ok(n) => {
                    self.buf.truncate(old + n);
                    self.bytes += n as u64;
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => self.buf.truncate(old),
                Err(e) => {
                    self.buf.truncate(old);
                    tracing::error!("read error after {} bytes: {e}", self.bytes);
                    self.io_error = Some(e);
                    self.eof = true;
                }
            }
        }
        self.avail()
    }

    /// Bytes available from the current position.
    pub fn avail(&self) -> usize {
        self.buf.len() - self.pos
    }

    /// The available bytes from the current position.
    pub fn rest(&self) -> &[u8] {
        &self.buf[self.pos..]
    }

    /// Step `n` bytes on (at most to the end of what is available).
    pub fn advance(&mut self, n: usize) {
        self.pos = (self.pos + n).min(self.buf.len());
    }

    /// True once the source has ended (what is available is all there is).
    pub fn at_eof(&self) -> bool {
        self.eof
    }

    /// Absolute offset of the current position in the source.
    pub fn offset(&self) -> u64 {
        self.base + self.pos as u64
    }

    /// Bytes read from the source so far.
    pub fn bytes_read(&self) -> u64 {
        self.bytes
    }

    pub fn io_error(&self) -> Option<&io::Error> {
        self.io_error.as_ref()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_slides_and_counts() {
        let data: Vec<u8> = (0..200_000u32).map(|i| (i % 251) as u8).collect();
        let mut b = LogBuf::new(data.as_slice());
        let mut seen = 0usize;
        while b.fill(1000) > 0 {
            let n = b.avail().min(777);
            assert_eq!(b.rest()[0], data[seen]);
            assert_eq!(b.offset(), seen as u64);
            b.advance(n);
            seen += n;
        }
        assert_eq!(seen, data.len());
        assert_eq!(b.bytes_read(), data.len() as u64);
        assert!(b.at_eof() && b.io_error().is_none());
    }
}
