//! `SocketCAN` at the edge: real DATCOS nodes on a Linux CAN interface. Frames
//! convert to and from the core's own `CanFrame`; what is not a DATCOS frame
//! (29-bit ids, remote frames, bus error frames) is refused with the reason,
//! so a noisy bus is reported, never misread.

use std::time::Duration;

use datcos_core::can::CanFrame;
use socketcan::{EmbeddedFrame, Frame as _, Socket as _, StandardId};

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
        match self.socket.read_frame() {
            Ok(frame) => Ok(Some(from_socketcan(&frame))),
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
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use socketcan::{CanErrorFrame, ExtendedId};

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
    fn opening_a_missing_interface_says_so() {
        let err = SocketCanPort::open("datcos-none0", Duration::from_millis(10))
            .err()
            .unwrap();
        let text = err.to_string();
        assert!(text.contains("CAN interface 'datcos-none0'"), "{text}");
        assert!(text.contains("ip link show datcos-none0"), "{text}");
    }
}
