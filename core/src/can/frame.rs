//! The raw CAN 2.0A data frame that every DATCOS message travels in.

use super::CanError;

/// Largest standard (11-bit) CAN identifier.
pub const MAX_STANDARD_ID: u16 = 0x7FF;

/// Most data bytes of a classic CAN frame.
pub const MAX_DATA_LEN: usize = 8;

/// One classic CAN data frame with an 11-bit identifier.
///
/// Core is pure, so this is our own type, not `socketcan`'s; the agent converts
/// at the edge. The fields are private so that a frame can never hold an id
/// above [`MAX_STANDARD_ID`] or more than [`MAX_DATA_LEN`] bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct CanFrame {
    id: u16,
    len: u8,
    data: [u8; MAX_DATA_LEN],
}

impl CanFrame {
    /// A frame with identifier `id` carrying `data`; rejects ids above
    /// 0x7FF and more than 8 bytes.
    pub fn new(id: u16, data: &[u8]) -> Result<Self, CanError> {
        if id > MAX_STANDARD_ID {
            return Err(CanError::IdOutOfRange { id });
        }
        if data.len() > MAX_DATA_LEN {
            return Err(CanError::TooLong { len: data.len() });
        }
        let mut bytes = [0; MAX_DATA_LEN];
        for (dst, src) in bytes.iter_mut().zip(data) {
            *dst = *src;
        }
        Ok(Self {
            id,
            len: data.len() as u8,
            data: bytes,
        })
    }

    /// A frame from an id the caller built in range and a payload whose size
    /// the compiler checks; infallible, for the encoders.
    pub(crate) fn from_payload<const N: usize>(id: u16, payload: [u8; N]) -> Self {
        const { assert!(N <= MAX_DATA_LEN, "a CAN payload has at most 8 bytes") };
        let mut data = [0; MAX_DATA_LEN];
        for (dst, src) in data.iter_mut().zip(payload) {
            *dst = src;
        }
        Self {
            id: id & MAX_STANDARD_ID,
            len: N as u8,
            data,
        }
    }

    /// The 11-bit identifier.
    pub fn id(&self) -> u16 {
        self.id
    }

    /// Number of data bytes (the DLC), 0 to 8.
    pub fn len(&self) -> u8 {
        self.len
    }

    /// Whether the frame carries no data bytes.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The data bytes actually carried.
    pub fn data(&self) -> &[u8] {
        // `len` never exceeds 8 by construction; the fallback only keeps this
        // free of any panic path.
        self.data.get(..usize::from(self.len)).unwrap_or(&self.data)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn new_keeps_id_and_bytes() {
        let frame = CanFrame::new(0x123, &[1, 2, 3]).expect("valid");
        assert_eq!(frame.id(), 0x123);
        assert_eq!(frame.len(), 3);
        assert_eq!(frame.data(), &[1, 2, 3]);
        assert!(!frame.is_empty());
        assert!(CanFrame::new(0x7FF, &[]).expect("valid").is_empty());
        assert_eq!(CanFrame::new(0, &[0; 8]).expect("valid").data(), &[0; 8]);
    }

    #[test]
    fn id_above_eleven_bits_is_rejected() {
        assert_eq!(
            CanFrame::new(0x800, &[]),
            Err(CanError::IdOutOfRange { id: 0x800 })
        );
        assert_eq!(
            CanFrame::new(u16::MAX, &[1]),
            Err(CanError::IdOutOfRange { id: u16::MAX })
        );
    }

    #[test]
    fn more_than_eight_bytes_is_rejected() {
        assert_eq!(
            CanFrame::new(0x10, &[0; 9]),
            Err(CanError::TooLong { len: 9 })
        );
    }

    #[test]
    fn from_payload_pads_with_zeros() {
        let frame = CanFrame::from_payload(0x42, [9, 8]);
        assert_eq!(frame, CanFrame::new(0x42, &[9, 8]).expect("valid"));
        assert_eq!(frame.data, [9, 8, 0, 0, 0, 0, 0, 0]);
    }
}
