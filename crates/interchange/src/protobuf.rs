//! The few protocol-buffer encodings an ONNX file needs, written by hand (see
//! [`super::onnx`] for why): varints, length-delimited fields, and a message builder.
//!
//! Wire format: every field is a key `(field_number << 3) | wire_type` as a varint, then its
//! value: wire type 0 a varint (int32, int64, enum), 2 a length (varint) and that many bytes
//! (string, bytes, embedded message), 5 four little-endian bytes (float).

/// A message being built: its encoded fields, in the order written.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Message(pub Vec<u8>);

/// Append `v` as a base-128 varint (7 bits a byte, least significant first, high bit = more).
pub fn varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8 & 0x7f) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

impl Message {
    pub fn new() -> Self {
        Message(Vec::new())
    }

    fn key(&mut self, field: u32, wire: u8) {
        varint(&mut self.0, (u64::from(field) << 3) | u64::from(wire));
    }

    /// An `int64` / `int32` / enum field (negative values as ten-byte two's complement).
    pub fn int(mut self, field: u32, v: i64) -> Self {
        self.key(field, 0);
        varint(&mut self.0, v as u64);
        self
    }

    /// A `float` field.
    pub fn float(mut self, field: u32, v: f32) -> Self {
        self.key(field, 5);
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// A `bytes` field.
    pub fn bytes(mut self, field: u32, v: &[u8]) -> Self {
        self.key(field, 2);
        varint(&mut self.0, v.len() as u64);
        self.0.extend_from_slice(v);
        self
    }

    /// A `string` field.
    pub fn string(self, field: u32, v: &str) -> Self {
        self.bytes(field, v.as_bytes())
    }

    /// An embedded message field.
    pub fn message(self, field: u32, m: &Message) -> Self {
        self.bytes(field, &m.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The examples of the protocol-buffers encoding guide: 150 in field 1 is `08 96 01`, the
    /// string "testing" in field 2 is `12 07 74 65 73 74 69 6e 67`, -2 as int32 takes ten bytes.
    #[test]
    fn encodes_the_reference_examples() {
        assert_eq!(Message::new().int(1, 150).0, [0x08, 0x96, 0x01]);
        assert_eq!(
            Message::new().string(2, "testing").0,
            [0x12, 0x07, b't', b'e', b's', b't', b'i', b'n', b'g']
        );
        let neg = Message::new().int(1, -2).0;
        assert_eq!(neg.len(), 11);
        assert_eq!(&neg[1..], [0xfe, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x01]);
        assert_eq!(Message::new().float(3, 1.0).0, [0x1d, 0x00, 0x00, 0x80, 0x3f]);
        let inner = Message::new().int(1, 150);
        assert_eq!(Message::new().message(3, &inner).0, [0x1a, 0x03, 0x08, 0x96, 0x01]);
        let mut v = Vec::new();
        varint(&mut v, u64::MAX);
        assert_eq!(v.len(), 10);
    }
}
