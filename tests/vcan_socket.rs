//! SocketCAN on a real `vcan0`: frames written on one socket arrive, unchanged and in
//! order, on every other socket bound to the interface.
//!
//! This checks the ground the gateway stands on (the kernel's CAN_RAW sockets through
//! `socketcan` 4, blocking and tokio) before any of our own bus code is involved:
//! classical data frames with standard and extended ids, empty payloads and remote
//! frames. It needs `vcan0`, so it is `#[ignore]`d in a plain `cargo test` and runs (with `--ignored`) through
//! `scripts/vcan-run` (natively or in a QEMU VM), which `scripts/test` does.
//!
//! Tests in one binary run in parallel on the same `vcan0`, so each test owns a block of
//! ids; its receivers set a kernel filter for it and also skip foreign frames themselves,
//! because a socket is bound (and receives everything) before its filter can be set.

mod common;

use std::io::ErrorKind;
use std::time::Duration;

use common::vcan::{require_vcan0, IFACE};

use socketcan::{
    CanFilter, CanFrame, EmbeddedFrame, ExtendedId, Frame, Id, Socket, SocketOptions, StandardId,
};

/// Guards against a hang only (a frame that never comes); the tests never judge speed.
const READ_TIMEOUT: Duration = Duration::from_secs(20);

const CAN_EFF_FLAG: u32 = 0x8000_0000;

/// A frame as the test compares it: what a receiver must see for what was sent.
#[derive(Debug, Clone, PartialEq, Eq)]
struct FrameView {
    extended: bool,
    raw_id: u32,
    remote: bool,
    dlc: usize,
    data: Vec<u8>,
}

impl FrameView {
    fn of(frame: &CanFrame) -> Self {
        FrameView {
            extended: frame.is_extended(),
            raw_id: frame.raw_id(),
            remote: frame.is_remote_frame(),
            dlc: frame.dlc(),
            data: frame.data().to_vec(),
        }
    }
}

/// The id block a test owns: standard ids `std_base..std_base+16` and extended ids
/// `ext_base..ext_base+16`.
#[derive(Debug, Clone, Copy)]
struct IdBlock {
    std_base: u16,
    ext_base: u32,
}

impl IdBlock {
    /// Whether a frame belongs to this block.
    fn contains(self, frame: &FrameView) -> bool {
        if frame.extended {
            frame.raw_id & !0xF == self.ext_base
        } else {
            frame.raw_id & !0xF == u32::from(self.std_base)
        }
    }

    /// Receive filters that pass this block's data and remote frames and nothing else.
    fn filters(self) -> [CanFilter; 2] {
        [
            CanFilter::new(u32::from(self.std_base), CAN_EFF_FLAG | 0x7F0),
            CanFilter::new(CAN_EFF_FLAG | self.ext_base, CAN_EFF_FLAG | 0x1FFF_FFF0),
        ]
    }

    fn standard(self, offset: u16) -> Id {
        match StandardId::new(self.std_base + (offset & 0xF)) {
            Some(id) => Id::Standard(id),
            None => panic!("standard id block {:#x} out of range", self.std_base),
        }
    }

    fn extended(self, offset: u32) -> Id {
        match ExtendedId::new(self.ext_base + (offset & 0xF)) {
            Some(id) => Id::Extended(id),
            None => panic!("extended id block {:#x} out of range", self.ext_base),
        }
    }
}

/// A deterministic mix of frame kinds: full and short classical frames with standard and
/// extended ids, empty data frames and remote frames (with and without a DLC).
fn test_frames(block: IdBlock, count: usize) -> Vec<CanFrame> {
    (0..count)
        .map(|i| {
            let seq = i as u8;
            let data: Vec<u8> = (0..8)
                .map(|k| seq.wrapping_mul(31).wrapping_add(k))
                .collect();
            let offset = (i % 16) as u16;
            let frame = match i % 6 {
                0 => CanFrame::new(block.standard(offset), &data),
                1 => CanFrame::new(block.extended(u32::from(offset)), &data[..5]),
                2 => CanFrame::new(block.standard(offset), &[]),
                3 => CanFrame::new_remote(block.standard(offset), 4),
                4 => CanFrame::new_remote(block.extended(u32::from(offset)), 0),
                _ => CanFrame::new(block.extended(u32::from(offset)), &data),
            };
            match frame {
                Some(frame) => frame,
                None => panic!("test frame {i} could not be built"),
            }
        })
        .collect()
}

fn open_blocking(filters: &[CanFilter]) -> socketcan::CanSocket {
    require_vcan0();
    let socket = match socketcan::CanSocket::open(IFACE) {
        Ok(socket) => socket,
        Err(e) => panic!("cannot open a CAN_RAW socket on {IFACE}: {e}"),
    };
    if let Err(e) = socket.set_filters(filters) {
        panic!("cannot set receive filters: {e}");
    }
    if let Err(e) = socket.set_read_timeout(READ_TIMEOUT) {
        panic!("cannot set a read timeout: {e}");
    }
    socket
}

/// The next `count` frames that `wanted` accepts; others (another test's frames that
/// arrived before the filter was set) are skipped.
fn receive_blocking(
    socket: &socketcan::CanSocket,
    count: usize,
    wanted: impl Fn(&FrameView) -> bool,
) -> Vec<FrameView> {
    let mut received = Vec::with_capacity(count);
    while received.len() < count {
        match socket.read_frame() {
            Ok(frame) => {
                let view = FrameView::of(&frame);
                if wanted(&view) {
                    received.push(view);
                }
            }
            Err(e) => panic!("frame {} of {count} did not arrive: {e}", received.len()),
        }
    }
    received
}

async fn receive_async(
    socket: &socketcan::tokio::CanSocket,
    count: usize,
    wanted: impl Fn(&FrameView) -> bool,
) -> Vec<FrameView> {
    let mut received = Vec::with_capacity(count);
    while received.len() < count {
        match tokio::time::timeout(READ_TIMEOUT, socket.read_frame()).await {
            Ok(Ok(frame)) => {
                let view = FrameView::of(&frame);
                if wanted(&view) {
                    received.push(view);
                }
            }
            Ok(Err(e)) => panic!("reading frame {} of {count} failed: {e}", received.len()),
            Err(_) => panic!("frame {} of {count} did not arrive", received.len()),
        }
    }
    received
}

/// After the expected frames, no further wanted frame may be queued: nothing duplicated.
fn assert_no_more(socket: &socketcan::CanSocket, wanted: impl Fn(&FrameView) -> bool) {
    if let Err(e) = socket.set_nonblocking(true) {
        panic!("cannot make the socket non-blocking: {e}");
    }
    loop {
        match socket.read_frame() {
            Ok(frame) => {
                let view = FrameView::of(&frame);
                assert!(!wanted(&view), "unexpected extra frame {view:?}");
            }
            Err(e) => {
                assert_eq!(e.kind(), ErrorKind::WouldBlock, "unexpected error: {e}");
                return;
            }
        }
    }
}

#[test]
#[ignore = "needs a real vcan0: scripts/test runs it through scripts/vcan-run with --ignored"]
fn blocking_sockets_deliver_every_frame_to_every_other_socket_in_order() {
    let block = IdBlock {
        std_base: 0x010,
        ext_base: 0x1234_5670,
    };
    let receivers = [
        open_blocking(&block.filters()),
        open_blocking(&block.filters()),
    ];
    let sender = open_blocking(&block.filters());
    let frames = test_frames(block, 120);
    let expected: Vec<FrameView> = frames.iter().map(FrameView::of).collect();

    // 120 frames fit in a receive queue, so sending all first cannot drop any.
    for (i, frame) in frames.iter().enumerate() {
        if let Err(e) = sender.write_frame(frame) {
            panic!("writing frame {i} failed: {e}");
        }
    }

    for receiver in &receivers {
        let received = receive_blocking(receiver, expected.len(), |f| block.contains(f));
        assert_eq!(received, expected);
        assert_no_more(receiver, |f| block.contains(f));
    }
    // A socket does not receive its own frames (CAN_RAW_RECV_OWN_MSGS is off by default).
    assert_no_more(&sender, |f| block.contains(f));
}

#[test]
#[ignore = "needs a real vcan0: scripts/test runs it through scripts/vcan-run with --ignored"]
fn remote_and_extended_frames_keep_their_flags() {
    let block = IdBlock {
        std_base: 0x7F0,
        ext_base: 0x1FFF_FFF0,
    };
    let receiver = open_blocking(&block.filters());
    let sender = open_blocking(&block.filters());
    // The extremes of both id spaces, and a standard and an extended frame with the same
    // number, which must stay distinct.
    let frames = [
        CanFrame::new(block.standard(0xF), &[0xFF; 8]),
        CanFrame::new(block.extended(0xF), &[0x00]),
        CanFrame::new_remote(block.standard(0xF), 8),
        CanFrame::new_remote(block.extended(0x0), 3),
        CanFrame::new(Id::Extended(ExtendedId::ZERO), &[0xA5; 2]),
    ];
    let frames: Vec<CanFrame> = frames
        .into_iter()
        .enumerate()
        .map(|(i, frame)| match frame {
            Some(frame) => frame,
            None => panic!("frame {i} could not be built"),
        })
        .collect();
    // Extended id 0 is outside this block's filter; add a receiver for it alone.
    let zero_receiver = open_blocking(&[CanFilter::new(CAN_EFF_FLAG, CAN_EFF_FLAG | 0x1FFF_FFFF)]);

    for frame in &frames {
        if let Err(e) = sender.write_frame(frame) {
            panic!("writing {:?} failed: {e}", FrameView::of(frame));
        }
    }

    let received = receive_blocking(&receiver, 4, |f| block.contains(f));
    let expected = vec![
        FrameView {
            extended: false,
            raw_id: 0x7FF,
            remote: false,
            dlc: 8,
            data: vec![0xFF; 8],
        },
        FrameView {
            extended: true,
            raw_id: 0x1FFF_FFFF,
            remote: false,
            dlc: 1,
            data: vec![0x00],
        },
        FrameView {
            extended: false,
            raw_id: 0x7FF,
            remote: true,
            dlc: 8,
            data: vec![],
        },
        FrameView {
            extended: true,
            raw_id: 0x1FFF_FFF0,
            remote: true,
            dlc: 3,
            data: vec![],
        },
    ];
    assert_eq!(received, expected);
    assert_no_more(&receiver, |f| block.contains(f));

    let zero = receive_blocking(&zero_receiver, 1, |f| f.extended && f.raw_id == 0);
    assert_eq!(
        zero,
        vec![FrameView {
            extended: true,
            raw_id: 0,
            remote: false,
            dlc: 2,
            data: vec![0xA5; 2],
        }]
    );
    assert_no_more(&zero_receiver, |f| f.extended && f.raw_id == 0);
}

fn open_async(filters: &[CanFilter]) -> socketcan::tokio::CanSocket {
    require_vcan0();
    let socket = match socketcan::tokio::CanSocket::open(IFACE) {
        Ok(socket) => socket,
        Err(e) => panic!("cannot open a tokio CAN socket on {IFACE}: {e}"),
    };
    if let Err(e) = socket.set_filters(filters) {
        panic!("cannot set receive filters: {e}");
    }
    socket
}

#[tokio::test]
#[ignore = "needs a real vcan0: scripts/test runs it through scripts/vcan-run with --ignored"]
async fn tokio_sockets_carry_a_long_stream_in_order() {
    let block = IdBlock {
        std_base: 0x020,
        ext_base: 0x0ABC_DE00,
    };
    let receiver = open_async(&block.filters());
    let sender = open_async(&block.filters());
    let frames = test_frames(block, 2000);
    let expected: Vec<FrameView> = frames.iter().map(FrameView::of).collect();

    // Sent in batches, each received before the next is sent, so the stream is far
    // longer than a receive queue and none is ever dropped for lack of room.
    let mut received = Vec::with_capacity(frames.len());
    for batch in frames.chunks(50) {
        for frame in batch {
            if let Err(e) = sender.write_frame(*frame).await {
                panic!("writing {:?} failed: {e}", FrameView::of(frame));
            }
        }
        received.extend(receive_async(&receiver, batch.len(), |f| block.contains(f)).await);
    }
    assert_eq!(received, expected);
    loop {
        match receiver.try_read_frame() {
            Ok(frame) => {
                let view = FrameView::of(&frame);
                assert!(!block.contains(&view), "unexpected extra frame {view:?}");
            }
            Err(e) => {
                assert_eq!(e.kind(), ErrorKind::WouldBlock, "unexpected error: {e}");
                break;
            }
        }
    }
}

#[tokio::test]
#[ignore = "needs a real vcan0: scripts/test runs it through scripts/vcan-run with --ignored"]
async fn blocking_sender_and_tokio_receiver_interoperate() {
    let block = IdBlock {
        std_base: 0x030,
        ext_base: 0x0055_5500,
    };
    let receiver = open_async(&block.filters());
    let sender = open_blocking(&block.filters());
    let frames = test_frames(block, 60);
    let expected: Vec<FrameView> = frames.iter().map(FrameView::of).collect();

    for frame in &frames {
        if let Err(e) = sender.write_frame(frame) {
            panic!("writing {:?} failed: {e}", FrameView::of(frame));
        }
    }
    let received = receive_async(&receiver, expected.len(), |f| block.contains(f)).await;
    assert_eq!(received, expected);
}
