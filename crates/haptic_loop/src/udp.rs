//! UDP backends: the device or robot driver sends its state as protocol
//! messages (see [`crate::protocol`]) to the loop's socket and receives the
//! commands at its own address. The socket is non-blocking: each tick drains
//! what arrived (the latest valid state wins) and sends one command; these
//! two system calls are the only ones a UDP backend makes in the loop.
//! Rejected datagrams are counted, never fatal.

use std::net::{SocketAddr, UdpSocket};

use crate::device::{CommandMode, DeviceSample, HapticDevice, Robot, RobotCommand, RobotSample};
use crate::error::{HapticError, Result};
use crate::pose::Wrench;
use crate::protocol::{self, Decoder, Kind, MAX_MESSAGE_LEN};

/// Most datagrams drained per tick (a flood cannot stall the loop).
const MAX_DRAIN: usize = 64;

/// Counters of a UDP link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkStats {
    pub received: u64,
    pub accepted: u64,
    pub rejected: u64,
    pub sent: u64,
    pub send_errors: u64,
}

struct Link {
    socket: UdpSocket,
    peer: SocketAddr,
    decoder: Decoder,
    sequence: u64,
    buf: [u8; MAX_MESSAGE_LEN + 1],
    stats: LinkStats,
}

impl Link {
    fn new(bind: SocketAddr, peer: SocketAddr, state: Kind) -> Result<Self> {
        let socket = UdpSocket::bind(bind)
            .map_err(|e| HapticError::io(format!("binding UDP {bind}"), &e))?;
        socket
            .set_nonblocking(true)
            .map_err(|e| HapticError::io("making the UDP socket non-blocking", &e))?;
        Ok(Self {
            socket,
            peer,
            decoder: Decoder::new(state),
            sequence: 0,
            buf: [0; MAX_MESSAGE_LEN + 1],
            stats: LinkStats::default(),
        })
    }

    /// Drains pending datagrams, handing each to `decode`; true if one was accepted.
    fn drain(&mut self, mut decode: impl FnMut(&mut Decoder, &[u8]) -> bool) -> bool {
        let mut any = false;
        for _ in 0..MAX_DRAIN {
            match self.socket.recv_from(&mut self.buf) {
                Ok((n, from)) => {
                    self.stats.received += 1;
                    if from.ip() == self.peer.ip() && decode(&mut self.decoder, &self.buf[..n]) {
                        self.stats.accepted += 1;
                        any = true;
                    } else {
                        self.stats.rejected += 1;
                    }
                }
                Err(_) => break,
            }
        }
        any
    }

    fn send(&mut self, len: protocol::Result<usize>) {
        match len {
            Ok(n) => match self.socket.send_to(&self.buf[..n], self.peer) {
                Ok(_) => self.stats.sent += 1,
                Err(_) => self.stats.send_errors += 1,
            },
            Err(_) => self.stats.send_errors += 1,
        }
    }

    fn next_sequence(&mut self) -> u64 {
        self.sequence += 1;
        self.sequence
    }
}

/// A haptic device behind a UDP driver.
pub struct UdpDevice {
    link: Link,
    latest: DeviceSample,
}

impl UdpDevice {
    /// Listens on `bind` for device states from `peer`, sends commands to `peer`.
    pub fn new(bind: SocketAddr, peer: SocketAddr) -> Result<Self> {
        Ok(Self {
            link: Link::new(bind, peer, Kind::DeviceState)?,
            latest: DeviceSample::default(),
        })
    }

    pub fn stats(&self) -> LinkStats {
        self.link.stats
    }

    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.link.socket.local_addr().ok()
    }
}

impl HapticDevice for UdpDevice {
    fn read(&mut self, now_ns: u64) -> DeviceSample {
        let latest = &mut self.latest;
        self.link.drain(|d, bytes| match d.device_state(bytes) {
            Ok(m) => {
                *latest = DeviceSample {
                    stamp_ns: now_ns.max(1),
                    ..m.body
                };
                true
            }
            Err(_) => false,
        });
        self.latest
    }

    fn command(&mut self, wrench: &Wrench, now_ns: u64) {
        let seq = self.link.next_sequence();
        let n = protocol::encode_device_command(&mut self.link.buf, seq, now_ns, wrench);
        self.link.send(n);
    }
}

/// A robot behind a UDP driver.
pub struct UdpRobot {
    link: Link,
    latest: RobotSample,
    mode: CommandMode,
}

impl UdpRobot {
    pub fn new(bind: SocketAddr, peer: SocketAddr, mode: CommandMode) -> Result<Self> {
        Ok(Self {
            link: Link::new(bind, peer, Kind::RobotState)?,
            latest: RobotSample::default(),
            mode,
        })
    }

    pub fn stats(&self) -> LinkStats {
        self.link.stats
    }

    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.link.socket.local_addr().ok()
    }
}

impl Robot for UdpRobot {
    fn read(&mut self, now_ns: u64) -> RobotSample {
        let latest = &mut self.latest;
        self.link.drain(|d, bytes| match d.robot_state(bytes) {
            Ok(m) => {
                *latest = RobotSample {
                    stamp_ns: now_ns.max(1),
                    ..m.body
                };
                true
            }
            Err(_) => false,
        });
        self.latest
    }

    fn command(&mut self, command: &RobotCommand, now_ns: u64) {
        let seq = self.link.next_sequence();
        let n = protocol::encode_robot_command(&mut self.link.buf, seq, now_ns, command);
        self.link.send(n);
    }

    fn command_mode(&self) -> CommandMode {
        self.mode
    }
}
