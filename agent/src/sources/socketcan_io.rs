//! `SocketCAN` at the edge: real DATCOS nodes or motor controllers on a
//! Linux CAN interface. Frames convert to and from the core's own
//! `CanFrame` (DATCOS, 11-bit) or `RawFrame` (either width, for VESC and
//! `ODrive`); what cannot be read (29-bit ids on a DATCOS bus, remote
//! frames, bus error frames) is refused with the reason, so a noisy bus is
//! reported, never misread.

use std::time::Duration;

use datcos_core::can::{CanFrame, RawFrame};
use socketcan::{EmbeddedFrame, ExtendedId, Frame as _, Socket as _, StandardId};

/// A frame from the bus that DATCOS does not read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ForeignFrame {
    /// A 29-bit identifier.
    #[error("extended id 0x{0:08X} is not a DATCOS frame")]
    Extended(u32),
    /// A remote transmission request.
    #[error("remote frame for id 0x{0:03X} carries no DATCOS message")]
    Remote(u32),
    /// The controller reported a bus error.
    #[error("bus error: {0}")]
    BusError(String),
}

/// The core frame of a `SocketCAN` frame.
pub fn from_socketcan(frame: &socketcan::CanFrame) -> Result<CanFrame, ForeignFrame> {
    match frame {
        socketcan::CanFrame::Data(data) => {
            if data.is_extended() {
                return Err(ForeignFrame::Extended(data.raw_id()));
            }
            // A standard id is at most 0x7FF and data at most 8 bytes: valid.
            CanFrame::new(data.raw_id() as u16, data.data())
                .map_err(|e| ForeignFrame::BusError(e.to_string()))
        }
        socketcan::CanFrame::Remote(remote) => Err(ForeignFrame::Remote(remote.raw_id())),
        socketcan::CanFrame::Error(error) => {
            Err(ForeignFrame::BusError(error.into_error().to_string()))
        }
    }
}

/// The raw frame (11- or 29-bit) of a `SocketCAN` data frame, for the motor
/// controllers' protocols; remote and error frames are refused.
pub fn raw_from_socketcan(frame: &socketcan::CanFrame) -> Result<RawFrame, ForeignFrame> {
    match frame {
        socketcan::CanFrame::Data(data) => {
            let raw = if data.is_extended() {
                RawFrame::extended(data.raw_id(), data.data())
            } else {
                RawFrame::standard(data.raw_id() as u16, data.data())
            };
            raw.map_err(|e| ForeignFrame::BusError(e.to_string()))
        }
        socketcan::CanFrame::Remote(remote) => Err(ForeignFrame::Remote(remote.raw_id())),
        socketcan::CanFrame::Error(error) => {
            Err(ForeignFrame::BusError(error.into_error().to_string()))
        }
    }
}

/// The `SocketCAN` frame of a raw frame.
pub fn raw_to_socketcan(frame: &RawFrame) -> socketcan::CanFrame {
    // A raw frame's id fits its width and its data 8 bytes: both convert.
    let built = if frame.is_extended() {
        ExtendedId::new(frame.id()).and_then(|id| socketcan::CanFrame::new(id, frame.data()))
    } else {
        StandardId::new(frame.id() as u16).and_then(|id| socketcan::CanFrame::new(id, frame.data()))
    };
    built.unwrap_or_else(|| unreachable!("a raw frame always fits a CAN frame"))
}

/// The `SocketCAN` frame of a core frame.
pub fn to_socketcan(frame: &CanFrame) -> socketcan::CanFrame {
    // A core frame's id fits 11 bits and its data 8 bytes: both always convert.
    let id = StandardId::new(frame.id()).unwrap_or(StandardId::ZERO);
    socketcan::CanFrame::new(id, frame.data())
        .unwrap_or_else(|| unreachable!("a core frame carries at most 8 bytes"))
}

/// A CAN interface carrying DATCOS nodes.
pub struct SocketCanPort {
    socket: socketcan::CanSocket,
    name: String,
}

impl SocketCanPort {
    /// Opens interface `name` (`can0`); reads wait at most `timeout`, or not
    /// at all when it is zero.
    pub fn open(name: &str, timeout: Duration) -> std::io::Result<Self> {
        let socket = socketcan::CanSocket::open(name).map_err(|e| {
            std::io::Error::new(
                e.kind(),
                format!("CAN interface '{name}': {e} (is it there and up? `ip link show {name}`)"),
            )
        })?;
        if timeout.is_zero() {
            socket.set_nonblocking(true)?;
        } else {
            socket.set_read_timeout(timeout)?;
        }
        Ok(Self {
            socket,
            name: name.to_owned(),
        })
    }

    /// The interface's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The next frame, `Ok(None)` when the timeout passed; a frame that is not
    /// DATCOS's comes back as `Ok(Some(Err(..)))` for the caller to count.
    pub fn recv(&self) -> std::io::Result<Option<Result<CanFrame, ForeignFrame>>> {
        self.read(from_socketcan)
    }

    /// The next frame as `convert` reads it, `Ok(None)` when the timeout passed.
    fn read<T>(
        &self,
        convert: fn(&socketcan::CanFrame) -> Result<T, ForeignFrame>,
    ) -> std::io::Result<Option<Result<T, ForeignFrame>>> {
        match self.socket.read_frame() {
            Ok(frame) => Ok(Some(convert(&frame))),
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                Ok(None)
            }
            Err(e) => Err(e),
        }
    }

    /// Sends a frame to the nodes.
    pub fn send(&self, frame: &CanFrame) -> std::io::Result<()> {
        self.socket.write_frame(&to_socketcan(frame))
    }

    /// The next frame of any id width, `Ok(None)` when the timeout passed;
    /// a remote or error frame comes back as `Ok(Some(Err(..)))`.
    pub fn recv_raw(&self) -> std::io::Result<Option<Result<RawFrame, ForeignFrame>>> {
        self.read(raw_from_socketcan)
    }

    /// Sends a frame of any id width.
    pub fn send_raw(&self, frame: &RawFrame) -> std::io::Result<()> {
        self.socket.write_frame(&raw_to_socketcan(frame))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use socketcan::CanErrorFrame;

    #[test]
    fn datcos_frames_round_trip() {
        for data in [&[][..], &[1, 2, 3][..], &[0xFF; 8][..]] {
            let core = CanFrame::new(0x041, data).unwrap();
            let wire = to_socketcan(&core);
            assert_eq!(wire.raw_id(), 0x041);
            assert_eq!(from_socketcan(&wire).unwrap(), core);
        }
    }

    #[test]
    fn foreign_frames_are_refused_with_the_reason() {
        let extended =
            socketcan::CanFrame::new(ExtendedId::new(0x1234_5678).unwrap(), &[1]).unwrap();
        let err = from_socketcan(&extended).unwrap_err();
        assert_eq!(err, ForeignFrame::Extended(0x1234_5678));
        assert!(err.to_string().contains("0x12345678"));

        let remote = socketcan::CanFrame::remote_from_raw_id(0x041, 2).unwrap();
        assert!(matches!(
            from_socketcan(&remote),
            Err(ForeignFrame::Remote(0x041))
        ));

        // Bus-off, as the controller reports it.
        let error = CanErrorFrame::new_error(0x040, &[]).unwrap();
        let err = from_socketcan(&socketcan::CanFrame::Error(error)).unwrap_err();
        assert!(matches!(err, ForeignFrame::BusError(_)), "{err}");
    }

    #[test]
    fn controller_frames_of_both_widths_round_trip() {
        let vesc =
            RawFrame::extended(0x90C, &[0xFF, 0xFF, 0xB1, 0xE0, 0, 0x7B, 0xFE, 0x0C]).unwrap();
        let wire = raw_to_socketcan(&vesc);
        assert_eq!(wire.raw_id(), 0x90C);
        assert!(wire.is_extended());
        assert_eq!(raw_from_socketcan(&wire).unwrap(), vesc);
        let odrive = RawFrame::standard(0x069, &[0; 8]).unwrap();
        let wire = raw_to_socketcan(&odrive);
        assert!(!wire.is_extended());
        assert_eq!(raw_from_socketcan(&wire).unwrap(), odrive);
        let remote = socketcan::CanFrame::remote_from_raw_id(0x069, 8).unwrap();
        assert!(matches!(
            raw_from_socketcan(&remote),
            Err(ForeignFrame::Remote(0x069))
        ));
    }

    #[test]
    fn opening_a_missing_interface_says_so() {
        let err = SocketCanPort::open("datcos-none0", Duration::from_millis(10))
            .err()
            .unwrap();
        let text = err.to_string();
        assert!(text.contains("CAN interface 'datcos-none0'"), "{text}");
        assert!(text.contains("ip link show datcos-none0"), "{text}");
    }
}
