//! The typed errors of every decoder and encoder of the crate.

/// Why a datagram (or CAN frame) could not be decoded. Every variant carries the evidence.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    /// The datagram is not of a size the format allows.
    #[error("{format}: datagram of {actual} bytes, expected {expected}")]
    WrongLength {
        /// The format or message.
        format: &'static str,
        /// The allowed size(s), as text (e.g. `"9401 or 37452"`).
        expected: String,
        /// The datagram's size.
        actual: usize,
    },
    /// The header's own length field disagrees with the datagram's size.
    #[error("{format}: length field says {length_field} bytes follow, the datagram has {actual}")]
    LengthFieldMismatch {
        /// The format or message.
        format: &'static str,
        /// What the length field claims.
        length_field: u64,
        /// What is really there.
        actual: usize,
    },
    /// A service / method / message id this decoder does not know.
    #[error("{format}: unknown message (service {service_id}, method {method_id})")]
    UnknownMethod {
        /// The format.
        format: &'static str,
        /// The service id.
        service_id: u32,
        /// The method or message id.
        method_id: u32,
    },
    /// A count field larger than the format allows.
    #[error("{what}: count {count} exceeds the maximum of {max}")]
    BadCount {
        /// Which count.
        what: &'static str,
        /// The count read.
        count: usize,
        /// The largest allowed.
        max: usize,
    },
    /// A record ran past the end of the datagram.
    #[error("{what}: truncated, needs {needed} bytes, {available} available")]
    Truncated {
        /// Which record.
        what: &'static str,
        /// Bytes needed up to the end of the record.
        needed: usize,
        /// Bytes available.
        available: usize,
    },
    /// A value outside its documented range (NaN and infinities included).
    #[error("{field} of record {index:?} is {value}, outside [{min}, {max}]")]
    OutOfRange {
        /// Which field.
        field: &'static str,
        /// Which object / detection (0-based), `None` for header fields.
        index: Option<usize>,
        /// The value read.
        value: f64,
        /// Smallest allowed.
        min: f64,
        /// Largest allowed.
        max: f64,
    },
    /// A magic number that does not match.
    #[error("{format}: bad magic {found:#x}, expected {expected:#x}")]
    BadMagic {
        /// The format.
        format: &'static str,
        /// What was read.
        found: u32,
        /// What the format requires.
        expected: u32,
    },
    /// A format version this decoder does not read.
    #[error("{format}: unsupported version {version}")]
    UnsupportedVersion {
        /// The format.
        format: &'static str,
        /// The version read.
        version: u32,
    },
    /// The checksum does not match the content.
    #[error("{format}: checksum {found:#010x} does not match the computed {computed:#010x}")]
    BadChecksum {
        /// The format.
        format: &'static str,
        /// The checksum in the datagram.
        found: u32,
        /// The checksum of the content.
        computed: u32,
    },
    /// A CAN frame with a data length the message does not have.
    #[error("CAN id {can_id:#x}: DLC {dlc}, expected {expected}")]
    BadDlc {
        /// The CAN identifier.
        can_id: u32,
        /// The frame's data length.
        dlc: usize,
        /// The message's data length.
        expected: usize,
    },
}

/// Why a message could not be encoded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EncodeError {
    /// More records than the format has slots for.
    #[error("{what}: {count} records, the format holds at most {max}")]
    TooMany {
        /// Which list.
        what: &'static str,
        /// Records given.
        count: usize,
        /// Slots available.
        max: usize,
    },
    /// A value the format cannot represent.
    #[error("{field} of record {index:?} is {value}, representable range [{min}, {max}]")]
    OutOfRange {
        /// Which field.
        field: &'static str,
        /// Which record, `None` for header fields.
        index: Option<usize>,
        /// The value given.
        value: f64,
        /// Smallest representable.
        min: f64,
        /// Largest representable.
        max: f64,
    },
    /// A record the decoder would reject, so it is not sent.
    #[error("record would not decode: {reason}")]
    Invalid {
        /// What the decoder's validation says.
        reason: DecodeError,
    },
}
