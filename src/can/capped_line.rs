//! Reading text lines with a length cap, so a file without line ends cannot
//! exhaust memory; what is over the cap is skipped up to the next line end.

use std::io::{self, BufRead};

/// One line read by [`read_capped_line`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CappedLine {
    /// End of input: nothing was read.
    End,
    /// A line (without its `\n` / `\r\n`) is in the buffer.
    Line,
    /// The line was longer than the cap; the buffer holds its start.
    TooLong,
}

/// Reads the next line into `line` (cleared first), keeping at most `max`
/// bytes of it.
pub fn read_capped_line<R: BufRead>(
    input: &mut R,
    line: &mut Vec<u8>,
    max: usize,
) -> io::Result<CappedLine> {
    line.clear();
    let mut seen_any = false;
    let mut too_long = false;
    loop {
        let available = match input.fill_buf() {
            Ok(bytes) => bytes,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        if available.is_empty() {
            break;
        }
        seen_any = true;
        let newline = available.iter().position(|&b| b == b'\n');
        let (content_len, take) = match newline {
            Some(i) => (i, i + 1),
            None => (available.len(), available.len()),
        };
        // One byte over the cap, for a `\r` that belongs to the line end.
        let room = (max + 1).saturating_sub(line.len());
        too_long |= content_len > room;
        line.extend_from_slice(&available[..content_len.min(room)]);
        input.consume(take);
        if newline.is_some() {
            break;
        }
    }
    if !seen_any {
        return Ok(CappedLine::End);
    }
    if line.last() == Some(&b'\r') {
        line.pop();
    }
    if too_long || line.len() > max {
        line.truncate(max);
        Ok(CappedLine::TooLong)
    } else {
        Ok(CappedLine::Line)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn long_lines_are_cut_and_the_next_line_is_intact() {
        let text = format!("{}\r\nshort\n", "x".repeat(100));
        let mut input = text.as_bytes();
        let mut line = Vec::new();
        assert_eq!(
            read_capped_line(&mut input, &mut line, 10).unwrap(),
            CappedLine::TooLong
        );
        assert_eq!(line.len(), 10);
        assert_eq!(
            read_capped_line(&mut input, &mut line, 10).unwrap(),
            CappedLine::Line
        );
        assert_eq!(line, b"short");
        assert_eq!(
            read_capped_line(&mut input, &mut line, 10).unwrap(),
            CappedLine::End
        );
    }
}
