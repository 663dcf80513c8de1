//! A classic CAN data frame as the bus carries it, with an 11- or a 29-bit
//! identifier: what the motor controllers' protocols, candump logs and the
//! simulated bus share. DATCOS's own messages ride in the 11-bit
//! [`CanFrame`]; a VESC's need the 29-bit ids.

use super::bus_load::{extended_frame_bits_worst_case, frame_bits_worst_case};
use super::{CanError, CanFrame, MAX_DATA_LEN, MAX_STANDARD_ID};

/// Largest extended (29-bit) identifier.
pub const MAX_EXTENDED_ID: u32 = 0x1FFF_FFFF;

/// One classic data frame, standard or extended. The fields are private so
/// that the id always fits its width and the data 8 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct RawFrame {
    id: u32,
    extended: bool,
    len: u8,
    data: [u8; MAX_DATA_LEN],
}

impl RawFrame {
    fn build(id: u32, extended: bool, data: &[u8]) -> Result<Self, CanError> {
        if data.len() > MAX_DATA_LEN {
            return Err(CanError::TooLong { len: data.len() });
        }
        let mut bytes = [0; MAX_DATA_LEN];
        bytes[..data.len()].copy_from_slice(data);
        Ok(Self {
            id,
            extended,
            len: data.len() as u8,
            data: bytes,
        })
    }

    /// A frame with an 11-bit id.
    pub fn standard(id: u16, data: &[u8]) -> Result<Self, CanError> {
        if id > MAX_STANDARD_ID {
            return Err(CanError::IdOutOfRange { id });
        }
        Self::build(u32::from(id), false, data)
    }

    /// A frame with a 29-bit id.
    pub fn extended(id: u32, data: &[u8]) -> Result<Self, CanError> {
        if id > MAX_EXTENDED_ID {
            return Err(CanError::ExtendedIdOutOfRange { id });
        }
        Self::build(id, true, data)
    }

    /// The identifier.
    pub fn id(&self) -> u32 {
        self.id
    }

    /// Whether the id is a 29-bit one.
    pub fn is_extended(&self) -> bool {
        self.extended
    }

    /// The data bytes carried.
    pub fn data(&self) -> &[u8] {
        self.data.get(..usize::from(self.len)).unwrap_or(&self.data)
    }

    /// The DATCOS frame this is, if its id is a standard one.
    pub fn datcos(&self) -> Option<CanFrame> {
        if self.extended {
            return None;
        }
        CanFrame::new(self.id as u16, self.data()).ok()
    }

    /// The order of arbitration, lowest first: the 11 base-id bits decide,
    /// a standard frame beats an extended one of the same base (its IDE bit
    /// is dominant), then the 18 extension bits.
    pub fn arbitration_key(&self) -> u32 {
        if self.extended {
            (self.id >> 18) << 19 | 1 << 18 | (self.id & 0x3_FFFF)
        } else {
            self.id << 19
        }
    }

    /// Bit times on the wire with the most stuff bits its content can cause.
    pub fn bits_worst_case(&self) -> u32 {
        let len = usize::from(self.len);
        if self.extended {
            extended_frame_bits_worst_case(len)
        } else {
            frame_bits_worst_case(len)
        }
    }
}

impl From<CanFrame> for RawFrame {
    fn from(frame: CanFrame) -> Self {
        Self {
            id: u32::from(frame.id()),
            extended: false,
            len: frame.len(),
            data: {
                let mut data = [0; MAX_DATA_LEN];
                data[..frame.data().len()].copy_from_slice(frame.data());
                data
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_fit_their_width() {
        assert!(RawFrame::standard(0x7FF, &[]).is_ok());
        assert_eq!(
            RawFrame::standard(0x800, &[]),
            Err(CanError::IdOutOfRange { id: 0x800 })
        );
        assert!(RawFrame::extended(MAX_EXTENDED_ID, &[1]).is_ok());
        assert_eq!(
            RawFrame::extended(0x2000_0000, &[]),
            Err(CanError::ExtendedIdOutOfRange { id: 0x2000_0000 })
        );
        assert_eq!(
            RawFrame::extended(1, &[0; 9]),
            Err(CanError::TooLong { len: 9 })
        );
    }

    #[test]
    fn a_standard_frame_is_a_datcos_frame_and_an_extended_one_is_not() {
        let datcos = CanFrame::new(0x041, &[1, 2]).expect("valid");
        let raw = RawFrame::from(datcos);
        assert_eq!(raw.datcos(), Some(datcos));
        assert_eq!(raw.data(), &[1, 2]);
        let vesc = RawFrame::extended(0x041, &[1, 2]).expect("valid");
        assert_eq!(vesc.datcos(), None);
        assert!(vesc.is_extended());
    }

    #[test]
    fn arbitration_orders_base_ids_then_standard_before_extended() {
        let key = |f: Result<RawFrame, CanError>| f.expect("valid").arbitration_key();
        // Extended 0x0004_0000 has base id 1: it loses to standard 1 and
        // beats standard 2.
        let ext = key(RawFrame::extended(0x0004_0000, &[]));
        assert!(key(RawFrame::standard(1, &[])) < ext);
        assert!(ext < key(RawFrame::standard(2, &[])));
        assert!(key(RawFrame::extended(0x90C, &[])) < key(RawFrame::extended(0x90D, &[])));
        assert_eq!(
            RawFrame::extended(0, &[0; 8])
                .expect("valid")
                .bits_worst_case(),
            160
        );
    }
}
