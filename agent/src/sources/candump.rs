//! can-utils `candump -l` logs: one frame a line, `(SECONDS.MICROS) IFACE
//! ID#DATA`, the id in three hex digits for an 11-bit frame and eight for a
//! 29-bit one (a VESC's). The reader takes any `BufRead`, keeps line
//! numbers, and names what is wrong with a bad line; the writer produces the
//! same format, so recorded and simulated buses replay alike.

use std::fmt;
use std::io::BufRead;

use datcos_core::can::RawFrame;

/// One logged frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CandumpRecord {
    /// Capture time, microseconds since the Unix epoch.
    pub t_unix_us: i64,
    /// Interface name, as logged (`can0`).
    pub interface: String,
    /// The frame.
    pub frame: RawFrame,
}

impl fmt::Display for CandumpRecord {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let secs = self.t_unix_us.div_euclid(1_000_000);
        let micros = self.t_unix_us.rem_euclid(1_000_000);
        let id = self.frame.id();
        if self.frame.is_extended() {
            write!(f, "({secs}.{micros:06}) {} {id:08X}#", self.interface)?;
        } else {
            write!(f, "({secs}.{micros:06}) {} {id:03X}#", self.interface)?;
        }
        for byte in self.frame.data() {
            write!(f, "{byte:02X}")?;
        }
        Ok(())
    }
}

/// A line of a candump log that cannot be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("candump line {line}: {reason}")]
pub struct CandumpError {
    /// 1-based line number.
    pub line: usize,
    /// What is wrong.
    pub reason: String,
}

/// Reads one line; `None` for blank lines and `#` comments.
pub fn parse_line(text: &str) -> Result<Option<CandumpRecord>, String> {
    let text = text.trim();
    if text.is_empty() || text.starts_with('#') {
        return Ok(None);
    }
    let mut fields = text.split_whitespace();
    let stamp = fields.next().ok_or("missing timestamp")?;
    let interface = fields
        .next()
        .ok_or("missing interface after the timestamp")?;
    let body = fields.next().ok_or("missing ID#DATA after the interface")?;
    if let Some(extra) = fields.next() {
        return Err(format!("unexpected '{extra}' after the frame"));
    }
    let t_unix_us = parse_stamp(stamp)?;
    let frame = parse_frame(body)?;
    Ok(Some(CandumpRecord {
        t_unix_us,
        interface: interface.to_owned(),
        frame,
    }))
}

fn parse_stamp(stamp: &str) -> Result<i64, String> {
    let inner = stamp
        .strip_prefix('(')
        .and_then(|s| s.strip_suffix(')'))
        .ok_or_else(|| format!("timestamp '{stamp}' is not (SECONDS.MICROS)"))?;
    let (secs, micros) = inner
        .split_once('.')
        .ok_or_else(|| format!("timestamp '{stamp}' has no fraction"))?;
    let secs: i64 = secs
        .parse()
        .map_err(|_| format!("timestamp seconds '{secs}' are not a number"))?;
    if micros.len() != 6 || !micros.bytes().all(|b| b.is_ascii_digit()) {
        return Err(format!("timestamp fraction '{micros}' is not six digits"));
    }
    let micros: i64 = micros
        .parse()
        .map_err(|_| "bad timestamp fraction".to_owned())?;
    secs.checked_mul(1_000_000)
        .and_then(|us| us.checked_add(micros))
        .ok_or_else(|| format!("timestamp '{stamp}' is out of range"))
}

fn parse_frame(body: &str) -> Result<RawFrame, String> {
    if body.contains("##") {
        return Err("CAN FD frames (##) are not read here".into());
    }
    let (id, data) = body
        .split_once('#')
        .ok_or_else(|| format!("frame '{body}' has no '#' between id and data"))?;
    let extended = match id.len() {
        1..=3 => false,
        8 => true,
        _ => {
            return Err(format!(
                "id '{id}' is neither 3 hex digits (11-bit) nor 8 (29-bit)"
            ));
        }
    };
    let id = u32::from_str_radix(id, 16).map_err(|_| format!("id '{id}' is not hexadecimal"))?;
    if data.starts_with('R') {
        return Err("remote frames (R) carry no data to read".into());
    }
    if data.len() % 2 != 0 {
        return Err(format!("data '{data}' has an odd number of hex digits"));
    }
    let mut bytes = [0_u8; 8];
    let count = data.len() / 2;
    if count > bytes.len() {
        return Err(format!("{count} data bytes; a CAN frame carries at most 8"));
    }
    for (slot, pair) in bytes.iter_mut().zip(data.as_bytes().chunks(2)) {
        let text = std::str::from_utf8(pair).map_err(|_| "data is not text".to_owned())?;
        *slot = u8::from_str_radix(text, 16)
            .map_err(|_| format!("data byte '{text}' is not hexadecimal"))?;
    }
    let frame = if extended {
        RawFrame::extended(id, &bytes[..count])
    } else {
        // Three hex digits hold at most 0xFFF: the frame refuses above 0x7FF.
        RawFrame::standard(id as u16, &bytes[..count])
    };
    frame.map_err(|e| e.to_string())
}

/// Reads a candump log line by line.
pub struct CandumpReader<R> {
    lines: std::io::Lines<R>,
    line: usize,
}

impl<R: BufRead> CandumpReader<R> {
    /// A reader over `input`.
    pub fn new(input: R) -> Self {
        Self {
            lines: input.lines(),
            line: 0,
        }
    }
}

impl<R: BufRead> Iterator for CandumpReader<R> {
    type Item = Result<CandumpRecord, CandumpError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let text = self.lines.next()?;
            self.line += 1;
            let line = self.line;
            let result = text
                .map_err(|e| e.to_string())
                .and_then(|t| parse_line(&t))
                .map_err(|reason| CandumpError { line, reason });
            match result {
                Ok(None) => {}
                Ok(Some(record)) => return Some(Ok(record)),
                Err(e) => return Some(Err(e)),
            }
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {

        // Hostile logs: any line is read or refused with a reason, never a panic.
        #[test]
        fn any_line_is_read_or_refused_with_a_reason(line in "\\PC{0,80}") {
            if let Err(reason) = parse_line(&line) {
                prop_assert!(!reason.is_empty());
            }
        }

        // Lines of the right shape with any content in each field.
        #[test]
        fn shaped_lines_are_read_or_refused(
            secs in "-?[0-9]{0,21}", micros in "[0-9a-f]{0,8}", iface in "[a-z0-9]{1,8}",
            id in "[0-9A-Fa-fxR#]{0,9}", data in "[0-9A-Fa-fR#.]{0,20}",
        ) {
            let line = format!("({secs}.{micros}) {iface} {id}#{data}");
            if let Err(reason) = parse_line(&line) {
                prop_assert!(!reason.is_empty());
            }
        }

        // What the writer writes, the reader reads back the same.
        #[test]
        fn written_records_read_back(
            t_unix_us in any::<i64>(), id in 0..=0x1FFF_FFFF_u32, extended in any::<bool>(),
            data in prop::collection::vec(any::<u8>(), 0..=8),
        ) {
            let frame = if extended {
                RawFrame::extended(id, &data).unwrap()
            } else {
                RawFrame::standard((id & 0x7FF) as u16, &data).unwrap()
            };
            let record = CandumpRecord { t_unix_us, interface: "can0".into(), frame };
            prop_assert_eq!(parse_line(&record.to_string()).unwrap(), Some(record));
        }
    }

    #[test]
    fn reads_and_writes_the_log_format() {
        let line = "(1436509052.249713) can0 041#2A366C2BBA";
        let record = parse_line(line).unwrap().unwrap();
        assert_eq!(record.t_unix_us, 1_436_509_052_249_713);
        assert_eq!(record.interface, "can0");
        assert_eq!(record.frame.id(), 0x041);
        assert_eq!(record.frame.data(), &[0x2A, 0x36, 0x6C, 0x2B, 0xBA]);
        assert_eq!(record.to_string(), line);
        let empty = parse_line("(0.000001) vcan0 7FF#").unwrap().unwrap();
        assert!(empty.frame.data().is_empty());
        // A VESC's STATUS from controller 12, as candump logs a 29-bit id.
        let vesc = "(1.000000) can0 0000090C#FFFFB1E0007BFE0C";
        let record = parse_line(vesc).unwrap().unwrap();
        assert!(record.frame.is_extended());
        assert_eq!(record.frame.id(), 0x90C);
        assert_eq!(record.to_string(), vesc);
        assert_eq!(parse_line("  # a comment").unwrap(), None);
    }

    #[test]
    fn bad_lines_say_what_is_wrong() {
        let cases = [
            ("1436509052.249713 can0 041#00", "not (SECONDS.MICROS)"),
            ("(1436509052.2497) can0 041#00", "six digits"),
            ("(1.000000) can0", "missing ID#DATA"),
            ("(1.000000) can0 041-00", "no '#'"),
            ("(1.000000) can0 12345#00", "neither 3 hex digits"),
            ("(1.000000) can0 2FFFFFFF#00", "29-bit extended"),
            ("(1.000000) can0 800#00", "11-bit standard"),
            ("(1.000000) can0 04G#00", "not hexadecimal"),
            ("(1.000000) can0 041#0", "odd number"),
            ("(1.000000) can0 041#R", "remote frames"),
            ("(1.000000) can0 041##1001122", "CAN FD"),
            ("(1.000000) can0 041#001122334455667788", "8"),
            ("(1.000000) can0 041#00 junk", "unexpected 'junk'"),
        ];
        for (line, needle) in cases {
            let err = parse_line(line).unwrap_err();
            assert!(err.contains(needle), "{line}: {err}");
        }
    }

    #[test]
    fn reader_numbers_lines_and_goes_on_after_a_bad_one() {
        let log = "(1.000000) can0 041#01\n\ngarbage\n(1.001000) can0 042#02\n";
        let items: Vec<_> = CandumpReader::new(log.as_bytes()).collect();
        assert_eq!(items.len(), 3);
        assert_eq!(items[1].as_ref().unwrap_err().line, 3);
        assert_eq!(items[2].as_ref().unwrap().frame.id(), 0x042);
    }
}
