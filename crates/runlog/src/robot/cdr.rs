//! A reader of OMG CDR (XCDR1, as ROS 2 serialises messages): the 4-byte encapsulation
//! header, then primitives aligned to their own size relative to the end of that header.

/// Why a CDR payload could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CdrError {
    /// The payload ends before the field.
    #[error("cdr payload ends at byte {len} while reading {what} at byte {offset}")]
    Short {
        /// The field being read.
        what: &'static str,
        /// Where it starts (from the payload's first byte).
        offset: usize,
        /// The payload's length.
        len: usize,
    },
    /// The encapsulation header names a representation other than plain CDR.
    #[error("unsupported cdr encapsulation {0:#06x} (expected 0x0000 CDR_BE or 0x0001 CDR_LE)")]
    Encapsulation(u16),
    /// A string without its NUL terminator or not UTF-8.
    #[error("malformed cdr string at byte {offset}")]
    BadString {
        /// Where it starts.
        offset: usize,
    },
}

/// A cursor over one CDR payload.
#[derive(Debug)]
pub struct CdrReader<'a> {
    bytes: &'a [u8],
    /// Position in `bytes`.
    pos: usize,
    little_endian: bool,
}

/// Bytes of the encapsulation header; alignment counts from its end.
const HEADER: usize = 4;

impl<'a> CdrReader<'a> {
    /// Reads the encapsulation header of `bytes`.
    pub fn new(bytes: &'a [u8]) -> Result<Self, CdrError> {
        if bytes.len() < HEADER {
            return Err(CdrError::Short {
                what: "encapsulation header",
                offset: 0,
                len: bytes.len(),
            });
        }
        let kind = u16::from_be_bytes([bytes[0], bytes[1]]);
        let little_endian = match kind {
            0x0000 => false,
            0x0001 => true,
            other => return Err(CdrError::Encapsulation(other)),
        };
        Ok(Self {
            bytes,
            pos: HEADER,
            little_endian,
        })
    }

    fn take(&mut self, n: usize, align: usize, what: &'static str) -> Result<&'a [u8], CdrError> {
        let rel = self.pos - HEADER;
        let start = self.pos + (align - rel % align) % align;
        let end = start.checked_add(n).filter(|e| *e <= self.bytes.len());
        match end {
            Some(end) => {
                self.pos = end;
                Ok(&self.bytes[start..end])
            }
            None => Err(CdrError::Short {
                what,
                offset: start,
                len: self.bytes.len(),
            }),
        }
    }

    /// A `uint8` (or `bool`, `char`).
    pub fn u8(&mut self, what: &'static str) -> Result<u8, CdrError> {
        Ok(self.take(1, 1, what)?[0])
    }

    /// A `uint32`.
    pub fn u32(&mut self, what: &'static str) -> Result<u32, CdrError> {
        let b: [u8; 4] = self.take(4, 4, what)?.try_into().expect("4 bytes");
        Ok(if self.little_endian {
            u32::from_le_bytes(b)
        } else {
            u32::from_be_bytes(b)
        })
    }

    /// An `int32`.
    pub fn i32(&mut self, what: &'static str) -> Result<i32, CdrError> {
        Ok(self.u32(what)? as i32)
    }

    /// A `string`: a `uint32` length that counts the NUL terminator, then the bytes.
    pub fn string(&mut self, what: &'static str) -> Result<String, CdrError> {
        let len = self.u32(what)? as usize;
        let offset = self.pos;
        let raw = self.take(len, 1, what)?;
        match raw.split_last() {
            Some((0, text)) => std::str::from_utf8(text)
                .map(str::to_owned)
                .map_err(|_| CdrError::BadString { offset }),
            // Some writers send an empty string as length 0.
            None => Ok(String::new()),
            Some(_) => Err(CdrError::BadString { offset }),
        }
    }

    /// A `sequence<uint8>` (`uint8[]`): a `uint32` count, then the bytes.
    pub fn bytes(&mut self, what: &'static str) -> Result<&'a [u8], CdrError> {
        let len = self.u32(what)? as usize;
        self.take(len, 1, what)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_are_aligned_from_the_end_of_the_header() {
        // CDR_LE header, then u8 7 at offset 0, three padding bytes so that the u32 starts
        // at offset 4 (a multiple of 4), the u32 0x01020304, then the string "ab" (length 3
        // with its NUL) and a 2-byte sequence.
        let bytes = [
            0, 1, 0, 0, // header
            7, 0xAA, 0xAA, 0xAA, // u8 + padding
            4, 3, 2, 1, // u32 LE
            3, 0, 0, 0, b'a', b'b', 0, // string
            0, // padding to 4
            2, 0, 0, 0, 9, 8, // sequence<u8>
        ];
        let mut r = CdrReader::new(&bytes).unwrap();
        assert_eq!(r.u8("a").unwrap(), 7);
        assert_eq!(r.u32("b").unwrap(), 0x0102_0304);
        assert_eq!(r.string("c").unwrap(), "ab");
        assert_eq!(r.bytes("d").unwrap(), &[9, 8]);
        assert!(matches!(r.u8("e"), Err(CdrError::Short { .. })));
    }

    #[test]
    fn big_endian_and_bad_headers() {
        let be = [0, 0, 0, 0, 1, 2, 3, 4];
        assert_eq!(CdrReader::new(&be).unwrap().u32("x").unwrap(), 0x0102_0304);
        // 0x0007 is XCDR2's delimited little-endian: refused by name.
        let err = CdrReader::new(&[0, 7, 0, 0]).unwrap_err();
        assert_eq!(err, CdrError::Encapsulation(7));
        // A length that runs past the end is an error, not a panic or a huge allocation.
        let huge = [0, 1, 0, 0, 0xFF, 0xFF, 0xFF, 0x7F, b'x'];
        assert!(matches!(
            CdrReader::new(&huge).unwrap().bytes("data"),
            Err(CdrError::Short { .. })
        ));
    }
}
