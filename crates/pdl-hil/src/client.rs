//! The ECU's side of the protocol (`pdl ecu --udp`, Python's `pdl.hil`, docs/hil.md): say hello
//! to a plant, answer each sample's sensors with a command, stop at its end.

use std::io;
use std::net::{Ipv4Addr, Ipv6Addr, SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use pdl_core::control::ControllerState;
use pdl_core::control::command::Command;
use pdl_core::control::ecu::Ecu;
use pdl_core::plant::Sensors;

use crate::protocol::{MAX_DATAGRAM_BYTES, Message, decode, encode};

/// How long the ECU polls for the plant's next datagram before it blocks (µs).
const SPIN_US: u64 = 200;

/// How long an ECU says hello again while no sensors come (s).
pub const HELLO_EVERY_S: f64 = 0.1;

/// What the plant sent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// The sensors of sample `seq`: answer with [`PlantLink::send`].
    Sensors {
        /// The sample.
        seq: u64,
        /// What they read.
        sensors: Sensors,
    },
    /// The run ended.
    End,
}

/// Why the ECU's side stopped.
#[derive(Debug)]
pub enum ClientError {
    /// No plant answered, or it fell silent, within the time-out.
    Silent(String),
    /// The socket failed.
    Io(io::Error),
}

impl std::fmt::Display for ClientError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ClientError::Silent(why) => write!(f, "{why}"),
            ClientError::Io(e) => write!(f, "socket: {e}"),
        }
    }
}

impl From<io::Error> for ClientError {
    fn from(e: io::Error) -> Self {
        ClientError::Io(e)
    }
}

/// An ECU's link to a plant.
pub struct PlantLink {
    socket: UdpSocket,
    plant: SocketAddr,
    rx: Vec<u8>,
    tx: Vec<u8>,
    connected: bool,
    /// Datagrams from the plant that were not this protocol's, or from elsewhere.
    pub ignored: u64,
}

impl PlantLink {
    /// A link to the plant at `plant`, from an ephemeral port on the loopback (for a loopback
    /// plant) or on every interface.
    pub fn new(plant: SocketAddr) -> Result<Self, ClientError> {
        let local: SocketAddr = match (plant.ip().is_loopback(), plant) {
            (true, SocketAddr::V4(_)) => (Ipv4Addr::LOCALHOST, 0).into(),
            (true, SocketAddr::V6(_)) => (Ipv6Addr::LOCALHOST, 0).into(),
            (false, SocketAddr::V4(_)) => (Ipv4Addr::UNSPECIFIED, 0).into(),
            (false, SocketAddr::V6(_)) => (Ipv6Addr::UNSPECIFIED, 0).into(),
        };
        Ok(PlantLink {
            socket: UdpSocket::bind(local)?,
            plant,
            rx: vec![0; MAX_DATAGRAM_BYTES + 1],
            tx: Vec::with_capacity(MAX_DATAGRAM_BYTES),
            connected: false,
            ignored: 0,
        })
    }

    /// The next thing the plant sends, waiting at most `timeout_s`; hellos go out every
    /// [`HELLO_EVERY_S`] until the first sensors arrive.
    pub fn next(&mut self, timeout_s: f64) -> Result<Event, ClientError> {
        let deadline = Instant::now() + Duration::from_secs_f64(timeout_s);
        loop {
            let now = Instant::now();
            if now >= deadline {
                return Err(ClientError::Silent(format!(
                    "the plant at {} {} within {timeout_s} s",
                    self.plant,
                    if self.connected {
                        "sent nothing"
                    } else {
                        "did not answer"
                    }
                )));
            }
            let mut wait = deadline - now;
            if !self.connected {
                self.send_message(&Message::Hello)?;
                wait = wait.min(Duration::from_secs_f64(HELLO_EVERY_S));
            }
            // Poll first (an answer usually comes within tens of microseconds, and waking from
            // a blocking wait costs as much again on a virtual machine), then block.
            let spin_until = Instant::now() + Duration::from_micros(SPIN_US).min(wait);
            self.socket.set_nonblocking(true)?;
            let mut got = self.socket.recv_from(&mut self.rx);
            while matches!(&got, Err(e) if e.kind() == io::ErrorKind::WouldBlock) && Instant::now() < spin_until {
                std::hint::spin_loop();
                got = self.socket.recv_from(&mut self.rx);
            }
            self.socket.set_nonblocking(false)?;
            if matches!(&got, Err(e) if e.kind() == io::ErrorKind::WouldBlock) {
                self.socket.set_read_timeout(Some(wait.max(Duration::from_micros(1))))?;
                got = self.socket.recv_from(&mut self.rx);
            }
            match got {
                Ok((n, src)) if src == self.plant => match decode(&self.rx[..n]) {
                    Ok(Message::Sensors { seq, sensors }) => {
                        self.connected = true;
                        return Ok(Event::Sensors { seq, sensors });
                    }
                    Ok(Message::End { .. }) => return Ok(Event::End),
                    _ => self.ignored += 1,
                },
                Ok(_) => self.ignored += 1,
                Err(e) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut) => {}
                // A closed plant port reported back (ICMP): not there yet, say hello again.
                Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => {}
                Err(e) => return Err(e.into()),
            }
        }
    }

    /// Send the command answering sample `seq` at `t_s`.
    pub fn send(&mut self, seq: u64, t_s: f64, command: &Command) -> Result<(), ClientError> {
        self.send_message(&Message::Command {
            seq,
            t_s,
            command: *command,
        })
    }

    fn send_message(&mut self, msg: &Message) -> Result<(), ClientError> {
        encode(msg, &mut self.tx);
        match self.socket.send_to(&self.tx, self.plant) {
            Ok(_) => Ok(()),
            // Nobody there yet (a hello before the plant is up): the next hello tries again.
            Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => Ok(()),
            Err(e) => Err(e.into()),
        }
    }
}

/// What an ECU run did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EcuReport {
    /// Samples answered.
    pub answered: u64,
    /// Sensors sent again by the plant (a lost answer), answered again with the same command.
    pub repeated: u64,
    /// Sensors of a sample already past, ignored.
    pub stale: u64,
}

/// Run `ecu` against the plant on `link` until the plant's end (or `stop`); `timeout_s` bounds
/// every wait. The same sample's sensors sent again get the same command again.
pub fn run_ecu(
    link: &mut PlantLink,
    ecu: &Ecu,
    timeout_s: f64,
    stop: &dyn Fn() -> bool,
) -> Result<EcuReport, ClientError> {
    let mut memory = ControllerState::default();
    let mut report = EcuReport::default();
    let mut last: Option<(u64, f64, Command)> = None;
    while !stop() {
        match link.next(timeout_s)? {
            Event::End => break,
            Event::Sensors { seq, sensors } => match last {
                Some((s, t, c)) if s == seq => {
                    report.repeated += 1;
                    link.send(s, t, &c)?;
                }
                Some((s, _, _)) if seq < s => report.stale += 1,
                _ => {
                    let command = ecu.sample(&sensors.measurements(), &mut memory, seq);
                    link.send(seq, sensors.t_s, &command)?;
                    last = Some((seq, sensors.t_s, command));
                    report.answered += 1;
                }
            },
        }
    }
    Ok(report)
}
