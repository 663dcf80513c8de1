//! Any standard frame off the bus: decoding never panics, whatever decodes
//! re-encodes to a frame of the same id and length, and a node's threshold
//! assembler fed any sequence of transfer frames never panics and only
//! ever hands over a set that validates.
#![no_main]

use datcos_core::can::{CanFrame, CanMessage, ThresholdAssembler};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|bytes: &[u8]| {
    let mut assembler = ThresholdAssembler::new();
    // Frames of 2 id bytes, a length byte and up to 8 data bytes.
    let mut rest = bytes;
    while rest.len() >= 3 {
        let id = u16::from_le_bytes([rest[0], rest[1]]) & 0x7FF;
        let len = usize::from(rest[2] % 9).min(rest.len() - 3);
        let Ok(frame) = CanFrame::new(id, &rest[3..3 + len]) else {
            unreachable!("ids and lengths are in range");
        };
        rest = &rest[3 + len..];
        let Ok((node, message)) = CanMessage::decode(&frame) else {
            continue;
        };
        let again = message.encode(node);
        assert_eq!((again.id(), again.len()), (frame.id(), frame.len()));
        if let CanMessage::ThresholdTransfer(transfer) = &message
            && let Ok(Some(set)) = assembler.feed(transfer)
        {
            assert!(set.validate().is_ok(), "an assembled set validates");
        }
    }
});
