//! The append-only, durable file the MCAP writer writes into.
//!
//! The writer runs with seeking disabled, so chunks are assembled in memory and reach the
//! file whole: at every instant the file on disk is a byte prefix of the finished MCAP, which
//! is what makes a log cut by SIGKILL readable up to its last complete record.

use std::fs::File;
use std::io::{self, BufWriter, Seek, SeekFrom, Write};

/// A buffered file that only appends, reports its position, and whose `flush` also asks the
/// OS to put the data on disk (`sync_data`), so a flushed epoch survives a power cut too.
pub(crate) struct AppendOnlyFile {
    file: BufWriter<File>,
    position: u64,
}

impl AppendOnlyFile {
    pub(crate) fn new(file: File) -> Self {
        Self {
            file: BufWriter::with_capacity(256 * 1024, file),
            position: 0,
        }
    }
}

impl Write for AppendOnlyFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.file.write(buf)?;
        self.position += n as u64;
        Ok(n)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.file.flush()?;
        self.file.get_ref().sync_data()
    }
}

impl Seek for AppendOnlyFile {
    /// Only "where am I" queries are answered; the MCAP writer asks nothing else when
    /// seeking is disabled.
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        match pos {
            SeekFrom::Current(0) | SeekFrom::End(0) => Ok(self.position),
            SeekFrom::Start(p) if p == self.position => Ok(self.position),
            _ => Err(io::Error::new(
                io::ErrorKind::Unsupported,
                "the run log file is append-only",
            )),
        }
    }

    fn stream_position(&mut self) -> io::Result<u64> {
        Ok(self.position)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tracks_position_and_refuses_to_seek_back() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x");
        let mut f = AppendOnlyFile::new(File::create(&path).unwrap());
        f.write_all(b"abcde").unwrap();
        assert_eq!(f.stream_position().unwrap(), 5);
        assert!(f.seek(SeekFrom::Start(1)).is_err());
        f.flush().unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"abcde");
    }
}
