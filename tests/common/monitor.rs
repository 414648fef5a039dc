//! A socket that reads vcan0 in a thread until it has the frames a test
//! expects: when it has them, the kernel has delivered them to every socket
//! on the interface (a logger's or gateway's included), so the test may stop
//! that process without losing frames still in flight.

use std::thread::JoinHandle;

use ads_gateway::can::socketcan::convert::from_socketcan;
use ads_gateway::CanFrame;
use nix::sys::socket::{setsockopt, sockopt};
use socketcan::{CanFdSocket, Socket};

use super::child::HANG_GUARD;
use super::vcan::IFACE;

#[derive(Debug)]
pub struct Monitor {
    thread: JoinHandle<Vec<CanFrame>>,
}

impl Monitor {
    /// Starts reading; the next `count` frames on the bus are expected.
    pub fn start(count: usize) -> Self {
        Self::start_filtered(count, |_| true)
    }

    /// Starts reading; `count` frames that `wanted` accepts are expected,
    /// others are skipped.
    pub fn start_filtered(
        count: usize,
        wanted: impl Fn(&CanFrame) -> bool + Send + 'static,
    ) -> Self {
        let socket = CanFdSocket::open(IFACE).unwrap();
        // A big queue, so that the monitor itself never drops frames of a
        // burst (root; the TCG VM can be slow to schedule this thread).
        setsockopt(&socket, sockopt::RcvBufForce, &(16usize << 20)).unwrap();
        socket.set_read_timeout(HANG_GUARD).unwrap();
        let thread = std::thread::spawn(move || {
            let mut frames = Vec::with_capacity(count);
            while frames.len() < count {
                match socket.read_frame() {
                    Ok(frame) => {
                        let frame = from_socketcan(&frame).unwrap();
                        if wanted(&frame) {
                            frames.push(frame);
                        }
                    }
                    Err(e) => panic!("monitor: frame {} of {count} never came: {e}", frames.len()),
                }
            }
            frames
        });
        Monitor { thread }
    }

    /// The frames, once all have come.
    pub fn frames(self) -> Vec<CanFrame> {
        self.thread.join().unwrap()
    }
}
