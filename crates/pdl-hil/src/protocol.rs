//! The HIL protocol, version 1 (docs/hil.md): little-endian UDP datagrams of a 24-byte header
//! and CAN FD frames in SocketCAN's `struct canfd_frame` layout, each frame's signals described
//! once here, for the codec and for the DBC (`dbc.rs`) alike.
//!
//! Signals are IEEE-754 doubles (DBC value type 2) so a command crosses the bus to the bit and a
//! lockstep run over UDP is the run in one process; flags and counts are bytes. A later
//! SocketCAN transport sends the same frames on a `can0`: only the socket changes.

use std::fmt;

use pdl_core::control::command::{Command, MAX_EDGES, Timed};
use pdl_core::plant::Sensors;

/// First four bytes of every datagram.
pub const MAGIC: [u8; 4] = *b"PDLH";
/// The protocol's version; a datagram of another is refused.
pub const VERSION: u16 = 1;
/// Bytes of the header: magic, version (u16), kind (u8), frame count (u8), sequence (u64),
/// simulation time (f64, s).
pub const HEADER_BYTES: usize = 24;
/// Bytes of one frame: SocketCAN's `canfd_frame` (id u32, len u8, flags u8, two reserved bytes,
/// 64 data bytes).
pub const FRAME_BYTES: usize = 72;
/// Most frames a datagram carries.
pub const MAX_FRAMES: usize = 4;
/// The largest datagram (bytes); anything longer is malformed.
pub const MAX_DATAGRAM_BYTES: usize = HEADER_BYTES + MAX_FRAMES * FRAME_BYTES;
/// `canfd_frame.flags`: `CANFD_FDF`, the frame is a CAN FD frame.
pub const CANFD_FDF: u8 = 0x04;

/// What a datagram is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Kind {
    /// ECU → plant: here I am (first contact, or a restarted ECU reconnecting). No frames.
    Hello = 1,
    /// Plant → ECU: the sensors at sample `seq`.
    Sensors = 2,
    /// ECU → plant: the command for the period from sample `seq`.
    Command = 3,
    /// Plant → ECU: the run has ended at sample `seq`. No frames.
    End = 4,
}

/// How a signal's bytes read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    /// An IEEE-754 double, 8 bytes.
    Double,
    /// One byte, 0 or 1.
    Flag,
    /// One byte, 0 to [`MAX_EDGES`].
    Count,
}

/// One signal of a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Signal {
    /// Its name, with its unit (the DBC's).
    pub name: &'static str,
    /// First byte in the frame's data.
    pub byte: usize,
    /// How its bytes read.
    pub encoding: Encoding,
    /// Unit, for the DBC.
    pub unit: &'static str,
    /// Range, for the DBC.
    pub min: f64,
    /// See `min`.
    pub max: f64,
    /// What it means.
    pub comment: &'static str,
}

impl Signal {
    /// Bytes it takes.
    pub fn bytes(&self) -> usize {
        match self.encoding {
            Encoding::Double => 8,
            Encoding::Flag | Encoding::Count => 1,
        }
    }
}

/// One CAN FD frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// Its 11-bit identifier.
    pub id: u32,
    /// Its name.
    pub name: &'static str,
    /// Its data length (a CAN FD length: 12, 20, 32, 48 or 64 bytes here).
    pub len: u8,
    /// Who sends it: `ECU` or `PLANT`.
    pub sender: &'static str,
    /// Its signals.
    pub signals: &'static [Signal],
    /// What it carries.
    pub comment: &'static str,
}

const fn double(
    name: &'static str,
    byte: usize,
    unit: &'static str,
    min: f64,
    max: f64,
    comment: &'static str,
) -> Signal {
    Signal {
        name,
        byte,
        encoding: Encoding::Double,
        unit,
        min,
        max,
        comment,
    }
}

const fn flag(name: &'static str, byte: usize, comment: &'static str) -> Signal {
    Signal {
        name,
        byte,
        encoding: Encoding::Flag,
        unit: "",
        min: 0.0,
        max: 1.0,
        comment,
    }
}

const fn count(name: &'static str, byte: usize, comment: &'static str) -> Signal {
    Signal {
        name,
        byte,
        encoding: Encoding::Count,
        unit: "",
        min: 0.0,
        max: MAX_EDGES as f64,
        comment,
    }
}

/// Signals of the ECU's inlet frame.
pub mod inlet {
    use super::*;
    /// Coil current from the sample on.
    pub const CURRENT: Signal = double(
        "inlet_current_a",
        0,
        "A",
        0.0,
        10.0,
        "inlet coil current command from the sample on",
    );
    /// First edge's time.
    pub const EDGE1_T: Signal = double(
        "inlet_edge1_t_s",
        8,
        "s",
        0.0,
        1e9,
        "time of the first change within the period (simulation time)",
    );
    /// Current after the first edge.
    pub const EDGE1_CURRENT: Signal = double(
        "inlet_edge1_current_a",
        16,
        "A",
        0.0,
        10.0,
        "coil current command after the first change",
    );
    /// Second edge's time.
    pub const EDGE2_T: Signal = double(
        "inlet_edge2_t_s",
        24,
        "s",
        0.0,
        1e9,
        "time of the second change within the period",
    );
    /// Current after the second edge.
    pub const EDGE2_CURRENT: Signal = double(
        "inlet_edge2_current_a",
        32,
        "A",
        0.0,
        10.0,
        "coil current command after the second change",
    );
    /// How many edges are used.
    pub const EDGES: Signal = count("inlet_edge_count", 40, "how many of the two changes are used");
}

/// Signals of the ECU's outlet frame.
pub mod outlet {
    use super::*;
    /// First edge's time.
    pub const EDGE1_T: Signal = double(
        "outlet_edge1_t_s",
        0,
        "s",
        0.0,
        1e9,
        "time of the first change within the period (simulation time)",
    );
    /// Second edge's time.
    pub const EDGE2_T: Signal = double(
        "outlet_edge2_t_s",
        8,
        "s",
        0.0,
        1e9,
        "time of the second change within the period",
    );
    /// Command from the sample on.
    pub const OPEN: Signal = flag(
        "outlet_open",
        16,
        "outlet valve command from the sample on: 1 energised (open)",
    );
    /// Command after the first edge.
    pub const EDGE1_OPEN: Signal = flag("outlet_edge1_open", 17, "outlet command after the first change");
    /// Command after the second edge.
    pub const EDGE2_OPEN: Signal = flag("outlet_edge2_open", 18, "outlet command after the second change");
    /// How many edges are used.
    pub const EDGES: Signal = count("outlet_edge_count", 19, "how many of the two changes are used");
}

/// Signals of the ECU's motor frame.
pub mod motor {
    use super::*;
    /// Torque request.
    pub const TORQUE: Signal = double(
        "motor_torque_request_nm",
        0,
        "N.m",
        0.0,
        1e4,
        "regenerative torque request on the motor shaft",
    );
    /// Pump.
    pub const PUMP: Signal = flag("pump_on", 8, "the return pump runs");
}

/// Signals of the ECU's report frame.
pub mod report {
    use super::*;
    /// The ECU's estimate of the wheel pressure.
    pub const PW_ESTIMATE: Signal = double(
        "pw_estimate_pa",
        0,
        "Pa",
        -1e9,
        1e9,
        "the ECU's estimate of the wheel pressure (NaN if it keeps none); for the plant's KPIs only",
    );
    /// Releasing.
    pub const RELEASING: Signal = flag("releasing", 8, "the ECU is releasing pressure through the outlet");
}

/// Signals of the plant's frames.
pub mod sensors {
    use super::*;
    /// Master-cylinder pressure.
    pub const PM: Signal = double(
        "pm_pa",
        0,
        "Pa",
        -1e9,
        1e9,
        "master-cylinder pressure, the driver's demand",
    );
    /// Wheel pressure.
    pub const PW: Signal = double(
        "pw_pa",
        8,
        "Pa",
        -1e9,
        1e9,
        "front wheel-cylinder pressure (NaN where no sensor is fitted)",
    );
    /// Wheel-pressure sensor fitted.
    pub const PW_VALID: Signal = flag(
        "pw_valid",
        16,
        "a wheel-pressure sensor is fitted and pw_pa holds its reading",
    );
    /// Wheel speeds.
    pub const FL: Signal = double("wheel_speed_fl_rad_s", 0, "rad/s", -1e4, 1e4, "front left wheel speed");
    /// See `FL`.
    pub const FR: Signal = double(
        "wheel_speed_fr_rad_s",
        8,
        "rad/s",
        -1e4,
        1e4,
        "front right wheel speed (one front circuit is integrated: as FL)",
    );
    /// See `FL`.
    pub const RL: Signal = double("wheel_speed_rl_rad_s", 16, "rad/s", -1e4, 1e4, "rear left wheel speed");
    /// See `FL`.
    pub const RR: Signal = double(
        "wheel_speed_rr_rad_s",
        24,
        "rad/s",
        -1e4,
        1e4,
        "rear right wheel speed (as RL)",
    );
    /// Vehicle speed.
    pub const SPEED: Signal = double("vehicle_speed_m_s", 0, "m/s", -1e3, 1e3, "vehicle speed");
    /// Motor speed.
    pub const MOTOR_SPEED: Signal = double("motor_speed_rad_s", 8, "rad/s", -1e5, 1e5, "motor speed");
    /// Motor torque.
    pub const MOTOR_TORQUE: Signal = double(
        "motor_torque_nm",
        16,
        "N.m",
        -1e4,
        1e4,
        "regenerative torque on the motor shaft, from the motor controller",
    );
    /// Battery state of charge.
    pub const SOC: Signal = double("battery_soc", 24, "", 0.0, 1.0, "battery state of charge");
    /// Battery charge current limit.
    pub const CHARGE_LIMIT: Signal = double(
        "battery_charge_limit_a",
        32,
        "A",
        0.0,
        1e4,
        "the charging current the battery accepts now",
    );
}

/// ECU → plant: the inlet valve's command.
pub const ECU_INLET: Frame = Frame {
    id: 0x200,
    name: "ECU_Inlet",
    len: 48,
    sender: "ECU",
    signals: &[
        inlet::CURRENT,
        inlet::EDGE1_T,
        inlet::EDGE1_CURRENT,
        inlet::EDGE2_T,
        inlet::EDGE2_CURRENT,
        inlet::EDGES,
    ],
    comment: "inlet coil current for the ECU period, with up to two timed changes",
};
/// ECU → plant: the outlet valve's command.
pub const ECU_OUTLET: Frame = Frame {
    id: 0x201,
    name: "ECU_Outlet",
    len: 20,
    sender: "ECU",
    signals: &[
        outlet::EDGE1_T,
        outlet::EDGE2_T,
        outlet::OPEN,
        outlet::EDGE1_OPEN,
        outlet::EDGE2_OPEN,
        outlet::EDGES,
    ],
    comment: "outlet valve command for the ECU period, with up to two timed changes; the valve acts outlet.delay_s later",
};
/// ECU → plant: the motor's request and the pump.
pub const ECU_MOTOR: Frame = Frame {
    id: 0x202,
    name: "ECU_Motor",
    len: 12,
    sender: "ECU",
    signals: &[motor::TORQUE, motor::PUMP],
    comment: "motor torque request and return pump",
};
/// ECU → plant: the ECU's report.
pub const ECU_REPORT: Frame = Frame {
    id: 0x203,
    name: "ECU_Report",
    len: 12,
    sender: "ECU",
    signals: &[report::PW_ESTIMATE, report::RELEASING],
    comment: "what the ECU reports of itself, for the plant's KPIs only",
};
/// Plant → ECU: pressures.
pub const PLANT_PRESSURES: Frame = Frame {
    id: 0x300,
    name: "PLANT_Pressures",
    len: 20,
    sender: "PLANT",
    signals: &[sensors::PM, sensors::PW, sensors::PW_VALID],
    comment: "brake pressures at the sample",
};
/// Plant → ECU: wheel speeds.
pub const PLANT_WHEELS: Frame = Frame {
    id: 0x301,
    name: "PLANT_Wheels",
    len: 32,
    sender: "PLANT",
    signals: &[sensors::FL, sensors::FR, sensors::RL, sensors::RR],
    comment: "wheel speeds at the sample",
};
/// Plant → ECU: vehicle, motor and battery.
pub const PLANT_VEHICLE: Frame = Frame {
    id: 0x302,
    name: "PLANT_Vehicle",
    len: 48,
    sender: "PLANT",
    signals: &[
        sensors::SPEED,
        sensors::MOTOR_SPEED,
        sensors::MOTOR_TORQUE,
        sensors::SOC,
        sensors::CHARGE_LIMIT,
    ],
    comment: "vehicle speed, motor speed and torque, battery state at the sample",
};

/// The frames of a command, in the order they are sent.
pub const COMMAND_FRAMES: [Frame; 4] = [ECU_INLET, ECU_OUTLET, ECU_MOTOR, ECU_REPORT];
/// The frames of the sensors, in the order they are sent.
pub const SENSOR_FRAMES: [Frame; 3] = [PLANT_PRESSURES, PLANT_WHEELS, PLANT_VEHICLE];

/// A signal where it sits in a datagram of its kind's frames: how a host that sees signals,
/// not datagrams (an FMU's variables), reads and writes them through the one codec.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placed {
    /// The signal.
    pub signal: Signal,
    /// Its first byte from the datagram's start.
    pub offset: usize,
}

/// Every signal of `frames` (a kind's, [`COMMAND_FRAMES`] or [`SENSOR_FRAMES`]), in order, placed
/// in a datagram of them.
pub fn placed(frames: &'static [Frame]) -> impl Iterator<Item = Placed> {
    frames.iter().enumerate().flat_map(|(i, f)| {
        f.signals.iter().map(move |s| Placed {
            signal: *s,
            offset: HEADER_BYTES + i * FRAME_BYTES + 8 + s.byte,
        })
    })
}

impl Placed {
    /// Its value in `datagram` (a flag or a count as 0, 1, 2).
    pub fn read(&self, datagram: &[u8]) -> f64 {
        let at = self.offset;
        match self.signal.encoding {
            Encoding::Double => f64::from_le_bytes(datagram[at..at + 8].try_into().expect("8 bytes")),
            Encoding::Flag | Encoding::Count => f64::from(datagram[at]),
        }
    }

    /// Write `value` into `datagram`; a flag takes 0 or 1, a count 0 to [`MAX_EDGES`], a double
    /// anything (the decoder and `plant::check_command` judge the command as a whole).
    pub fn write(&self, datagram: &mut [u8], value: f64) -> Result<(), String> {
        let at = self.offset;
        match self.signal.encoding {
            Encoding::Double => datagram[at..at + 8].copy_from_slice(&value.to_le_bytes()),
            Encoding::Flag | Encoding::Count => {
                let max = if self.signal.encoding == Encoding::Flag {
                    1
                } else {
                    MAX_EDGES
                };
                if !(value == value.trunc() && (0.0..=max as f64).contains(&value)) {
                    return Err(format!(
                        "{} = {value}: must be an integer in [0, {max}]",
                        self.signal.name
                    ));
                }
                datagram[at] = value as u8;
            }
        }
        Ok(())
    }
}

/// One decoded datagram.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Message {
    /// ECU → plant: here I am.
    Hello,
    /// Plant → ECU: the sensors at sample `seq`.
    Sensors {
        /// Sample index.
        seq: u64,
        /// What they read (their `t_s` is the header's time).
        sensors: Sensors,
    },
    /// ECU → plant: the command for the period from sample `seq` at `t_s`.
    Command {
        /// Sample index it answers.
        seq: u64,
        /// The sample's time (s).
        t_s: f64,
        /// The command.
        command: Command,
    },
    /// Plant → ECU: the run ended at sample `seq`.
    End {
        /// Last sample index.
        seq: u64,
        /// Its time (s).
        t_s: f64,
    },
}

/// Why a datagram was refused; every one is counted and dropped, none is fatal.
#[derive(Debug, Clone, PartialEq)]
pub enum Malformed {
    /// Shorter than its header or its frames.
    Truncated {
        /// Bytes received.
        len: usize,
        /// Bytes it needs.
        needed: usize,
    },
    /// Longer than the largest datagram or than its frames.
    Oversized {
        /// Bytes received.
        len: usize,
    },
    /// Not this protocol.
    Magic,
    /// Another version.
    Version(u16),
    /// An unknown kind.
    Kind(u8),
    /// The frames are not the kind's.
    Frames(String),
    /// A flag or count out of its range.
    Signal {
        /// The signal.
        name: &'static str,
        /// Its byte.
        value: u8,
    },
}

impl fmt::Display for Malformed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Malformed::Truncated { len, needed } => write!(f, "truncated: {len} bytes, needs {needed}"),
            Malformed::Oversized { len } => write!(f, "oversized: {len} bytes"),
            Malformed::Magic => write!(f, "not a pdl HIL datagram (magic)"),
            Malformed::Version(v) => write!(f, "protocol version {v}, this plant speaks {VERSION}"),
            Malformed::Kind(k) => write!(f, "unknown kind {k}"),
            Malformed::Frames(why) => write!(f, "frames: {why}"),
            Malformed::Signal { name, value } => write!(f, "{name} = {value} out of range"),
        }
    }
}

/// A frame's data being written.
struct Data {
    bytes: [u8; 64],
}

impl Data {
    fn new() -> Self {
        Data { bytes: [0; 64] }
    }
    fn put(&mut self, s: &Signal, v: f64) {
        self.bytes[s.byte..s.byte + 8].copy_from_slice(&v.to_le_bytes());
    }
    fn put_byte(&mut self, s: &Signal, v: u8) {
        self.bytes[s.byte] = v;
    }
}

/// A frame's data being read.
struct Read<'a> {
    bytes: &'a [u8],
}

impl Read<'_> {
    fn get(&self, s: &Signal) -> f64 {
        let mut b = [0; 8];
        b.copy_from_slice(&self.bytes[s.byte..s.byte + 8]);
        f64::from_le_bytes(b)
    }
    fn byte(&self, s: &Signal) -> Result<u8, Malformed> {
        let v = self.bytes[s.byte];
        let max = match s.encoding {
            Encoding::Flag => 1,
            _ => MAX_EDGES as u8,
        };
        if v > max {
            return Err(Malformed::Signal { name: s.name, value: v });
        }
        Ok(v)
    }
    fn flag(&self, s: &Signal) -> Result<bool, Malformed> {
        Ok(self.byte(s)? == 1)
    }
}

fn header(out: &mut Vec<u8>, kind: Kind, frames: usize, seq: u64, t_s: f64) {
    out.clear();
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.push(kind as u8);
    out.push(frames as u8);
    out.extend_from_slice(&seq.to_le_bytes());
    out.extend_from_slice(&t_s.to_le_bytes());
}

fn frame(out: &mut Vec<u8>, f: &Frame, data: &Data) {
    out.extend_from_slice(&f.id.to_le_bytes());
    out.push(f.len);
    out.push(CANFD_FDF);
    out.extend_from_slice(&[0, 0]);
    out.extend_from_slice(&data.bytes);
}

fn timed_f64(d: &mut Data, t: &Timed<f64>, level: &Signal, edges: [(&Signal, &Signal); 2], n: &Signal) {
    d.put(level, t.level);
    for (i, (ts, vs)) in edges.iter().enumerate() {
        let (te, ve) = if i < t.count { t.edges[i] } else { (0.0, 0.0) };
        d.put(ts, te);
        d.put(vs, ve);
    }
    d.put_byte(n, t.count as u8);
}

/// Encode `msg` into `out` (cleared first).
pub fn encode(msg: &Message, out: &mut Vec<u8>) {
    match msg {
        Message::Hello => header(out, Kind::Hello, 0, 0, 0.0),
        Message::End { seq, t_s } => header(out, Kind::End, 0, *seq, *t_s),
        Message::Sensors { seq, sensors: s } => {
            header(out, Kind::Sensors, SENSOR_FRAMES.len(), *seq, s.t_s);
            let mut d = Data::new();
            d.put(&sensors::PM, s.pm_pa);
            d.put(&sensors::PW, s.pw_pa);
            d.put_byte(&sensors::PW_VALID, u8::from(!s.pw_pa.is_nan()));
            frame(out, &PLANT_PRESSURES, &d);
            let mut d = Data::new();
            d.put(&sensors::FL, s.wheel_speed_front_rad_s);
            d.put(&sensors::FR, s.wheel_speed_front_rad_s);
            d.put(&sensors::RL, s.wheel_speed_rear_rad_s);
            d.put(&sensors::RR, s.wheel_speed_rear_rad_s);
            frame(out, &PLANT_WHEELS, &d);
            let mut d = Data::new();
            d.put(&sensors::SPEED, s.vehicle_speed_m_s);
            d.put(&sensors::MOTOR_SPEED, s.motor_speed_rad_s);
            d.put(&sensors::MOTOR_TORQUE, s.motor_torque_nm);
            d.put(&sensors::SOC, s.battery_soc);
            d.put(&sensors::CHARGE_LIMIT, s.battery_charge_limit_a);
            frame(out, &PLANT_VEHICLE, &d);
        }
        Message::Command { seq, t_s, command: c } => {
            header(out, Kind::Command, COMMAND_FRAMES.len(), *seq, *t_s);
            let mut d = Data::new();
            timed_f64(
                &mut d,
                &c.inlet_current_a,
                &inlet::CURRENT,
                [
                    (&inlet::EDGE1_T, &inlet::EDGE1_CURRENT),
                    (&inlet::EDGE2_T, &inlet::EDGE2_CURRENT),
                ],
                &inlet::EDGES,
            );
            frame(out, &ECU_INLET, &d);
            let mut d = Data::new();
            let o = &c.outlet_open;
            d.put_byte(&outlet::OPEN, u8::from(o.level));
            for (i, (ts, vs)) in [
                (&outlet::EDGE1_T, &outlet::EDGE1_OPEN),
                (&outlet::EDGE2_T, &outlet::EDGE2_OPEN),
            ]
            .iter()
            .enumerate()
            {
                let (te, ve) = if i < o.count { o.edges[i] } else { (0.0, false) };
                d.put(ts, te);
                d.put_byte(vs, u8::from(ve));
            }
            d.put_byte(&outlet::EDGES, o.count as u8);
            frame(out, &ECU_OUTLET, &d);
            let mut d = Data::new();
            d.put(&motor::TORQUE, c.torque_request_nm);
            d.put_byte(&motor::PUMP, u8::from(c.pump_on));
            frame(out, &ECU_MOTOR, &d);
            let mut d = Data::new();
            d.put(&report::PW_ESTIMATE, c.pw_estimate_pa);
            d.put_byte(&report::RELEASING, u8::from(c.releasing));
            frame(out, &ECU_REPORT, &d);
        }
    }
}

/// The frames of a datagram after its header, checked against the kind's list: each frame
/// once, in order, with its id and length.
fn frames<'a>(body: &'a [u8], expected: &[Frame]) -> Result<Vec<Read<'a>>, Malformed> {
    let mut out = Vec::with_capacity(expected.len());
    for (i, f) in expected.iter().enumerate() {
        let raw = &body[i * FRAME_BYTES..(i + 1) * FRAME_BYTES];
        let id = u32::from_le_bytes([raw[0], raw[1], raw[2], raw[3]]);
        if id != f.id {
            return Err(Malformed::Frames(format!(
                "frame {i} has id {id:#x}, expected {:#x} ({})",
                f.id, f.name
            )));
        }
        if raw[4] != f.len {
            return Err(Malformed::Frames(format!(
                "{} has length {}, expected {}",
                f.name, raw[4], f.len
            )));
        }
        out.push(Read { bytes: &raw[8..] });
    }
    Ok(out)
}

fn timed_f64_of(
    r: &Read<'_>,
    level: &Signal,
    edges: [(&Signal, &Signal); 2],
    n: &Signal,
) -> Result<Timed<f64>, Malformed> {
    let mut t = Timed::steady(r.get(level));
    for (ts, vs) in edges.iter().take(usize::from(r.byte(n)?)) {
        t.push(r.get(ts), r.get(vs));
    }
    Ok(t)
}

/// Decode a datagram; anything but a well-formed one of this version is [`Malformed`].
pub fn decode(bytes: &[u8]) -> Result<Message, Malformed> {
    let len = bytes.len();
    if len > MAX_DATAGRAM_BYTES {
        return Err(Malformed::Oversized { len });
    }
    if len < HEADER_BYTES {
        return Err(Malformed::Truncated {
            len,
            needed: HEADER_BYTES,
        });
    }
    if bytes[0..4] != MAGIC {
        return Err(Malformed::Magic);
    }
    let version = u16::from_le_bytes([bytes[4], bytes[5]]);
    if version != VERSION {
        return Err(Malformed::Version(version));
    }
    let kind = bytes[6];
    let n = usize::from(bytes[7]);
    let seq = u64::from_le_bytes(bytes[8..16].try_into().expect("8 bytes"));
    let t_s = f64::from_le_bytes(bytes[16..24].try_into().expect("8 bytes"));
    let expected: &[Frame] = match kind {
        1 | 4 => &[],
        2 => &SENSOR_FRAMES,
        3 => &COMMAND_FRAMES,
        k => return Err(Malformed::Kind(k)),
    };
    if n != expected.len() {
        return Err(Malformed::Frames(format!(
            "{n} frames, this kind has {}",
            expected.len()
        )));
    }
    let needed = HEADER_BYTES + n * FRAME_BYTES;
    if len < needed {
        return Err(Malformed::Truncated { len, needed });
    }
    if len > needed {
        return Err(Malformed::Oversized { len });
    }
    let f = frames(&bytes[HEADER_BYTES..], expected)?;
    Ok(match kind {
        1 => Message::Hello,
        4 => Message::End { seq, t_s },
        2 => {
            let (p, w, v) = (&f[0], &f[1], &f[2]);
            let pw_valid = p.flag(&sensors::PW_VALID)?;
            Message::Sensors {
                seq,
                sensors: Sensors {
                    t_s,
                    pm_pa: p.get(&sensors::PM),
                    pw_pa: if pw_valid { p.get(&sensors::PW) } else { f64::NAN },
                    wheel_speed_front_rad_s: w.get(&sensors::FL),
                    wheel_speed_rear_rad_s: w.get(&sensors::RL),
                    vehicle_speed_m_s: v.get(&sensors::SPEED),
                    motor_speed_rad_s: v.get(&sensors::MOTOR_SPEED),
                    motor_torque_nm: v.get(&sensors::MOTOR_TORQUE),
                    battery_soc: v.get(&sensors::SOC),
                    battery_charge_limit_a: v.get(&sensors::CHARGE_LIMIT),
                },
            }
        }
        _ => {
            let (i, o, m, r) = (&f[0], &f[1], &f[2], &f[3]);
            let inlet_current_a = timed_f64_of(
                i,
                &inlet::CURRENT,
                [
                    (&inlet::EDGE1_T, &inlet::EDGE1_CURRENT),
                    (&inlet::EDGE2_T, &inlet::EDGE2_CURRENT),
                ],
                &inlet::EDGES,
            )?;
            let mut outlet_open = Timed::steady(o.flag(&outlet::OPEN)?);
            let edges = [
                (&outlet::EDGE1_T, &outlet::EDGE1_OPEN),
                (&outlet::EDGE2_T, &outlet::EDGE2_OPEN),
            ];
            for (ts, vs) in edges.iter().take(usize::from(o.byte(&outlet::EDGES)?)) {
                outlet_open.push(o.get(ts), o.flag(vs)?);
            }
            Message::Command {
                seq,
                t_s,
                command: Command {
                    inlet_current_a,
                    outlet_open,
                    torque_request_nm: m.get(&motor::TORQUE),
                    pump_on: m.flag(&motor::PUMP)?,
                    pw_estimate_pa: r.get(&report::PW_ESTIMATE),
                    releasing: r.flag(&report::RELEASING)?,
                },
            }
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn placed_signals_read_what_encode_wrote_and_written_one_by_one_decode_to_the_command() {
        let c = a_command();
        let mut sent = Vec::new();
        encode(
            &Message::Command {
                seq: 3,
                t_s: 1.0,
                command: c,
            },
            &mut sent,
        );
        let mut rebuilt = Vec::new();
        encode(
            &Message::Command {
                seq: 3,
                t_s: 1.0,
                command: Command::SAFE,
            },
            &mut rebuilt,
        );
        let names: Vec<_> = placed(&COMMAND_FRAMES).map(|p| p.signal.name).collect();
        assert_eq!(names.len(), 16);
        assert_eq!(names[0], "inlet_current_a");
        for p in placed(&COMMAND_FRAMES) {
            p.write(&mut rebuilt, p.read(&sent)).unwrap();
        }
        assert_eq!(rebuilt, sent);
        let Ok(Message::Command { command, .. }) = decode(&rebuilt) else {
            panic!("a command")
        };
        assert_eq!(command, c);
        let count = placed(&COMMAND_FRAMES)
            .find(|p| p.signal.name == "inlet_edge_count")
            .unwrap();
        assert!(count.write(&mut rebuilt, 3.0).unwrap_err().contains("[0, 2]"));
        assert!(count.write(&mut rebuilt, 0.5).is_err());
        let flag = placed(&COMMAND_FRAMES).find(|p| p.signal.name == "pump_on").unwrap();
        assert!(flag.write(&mut rebuilt, 2.0).unwrap_err().contains("pump_on"));
        assert_eq!(rebuilt, sent, "a refused write changes nothing");
    }

    fn a_command() -> Command {
        let mut c = Command::SAFE;
        c.inlet_current_a = Timed::steady(0.1234);
        c.inlet_current_a.push(1.0004, 0.5);
        c.outlet_open.push(1.0002, true);
        c.outlet_open.push(1.0007, false);
        c.torque_request_nm = 12.5;
        c.pump_on = true;
        c.pw_estimate_pa = 1.5e6;
        c
    }

    #[test]
    fn a_command_and_sensors_cross_to_the_bit() {
        let mut buf = Vec::new();
        let msg = Message::Command {
            seq: 1000,
            t_s: 1.0,
            command: a_command(),
        };
        encode(&msg, &mut buf);
        assert_eq!(buf.len(), HEADER_BYTES + 4 * FRAME_BYTES);
        assert_eq!(format!("{:?}", decode(&buf).unwrap()), format!("{msg:?}"));
        let s = pdl_core::plant::initial_sensors(&pdl_core::Params::default(), false);
        let msg = Message::Sensors { seq: 0, sensors: s };
        encode(&msg, &mut buf);
        assert_eq!(format!("{:?}", decode(&buf).unwrap()), format!("{msg:?}"));
    }

    #[test]
    fn every_malformation_is_named() {
        let mut buf = Vec::new();
        encode(
            &Message::Command {
                seq: 3,
                t_s: 0.003,
                command: a_command(),
            },
            &mut buf,
        );
        assert!(matches!(decode(&buf[..10]), Err(Malformed::Truncated { .. })));
        assert!(matches!(decode(&buf[..100]), Err(Malformed::Truncated { .. })));
        let mut long = buf.clone();
        long.push(0);
        assert!(matches!(decode(&long), Err(Malformed::Oversized { .. })));
        assert!(matches!(decode(&[0u8; 2000]), Err(Malformed::Oversized { .. })));
        let mut b = buf.clone();
        b[0] = b'X';
        assert_eq!(decode(&b), Err(Malformed::Magic));
        let mut b = buf.clone();
        b[4] = 9;
        assert_eq!(decode(&b), Err(Malformed::Version(9)));
        let mut b = buf.clone();
        b[6] = 7;
        assert_eq!(decode(&b), Err(Malformed::Kind(7)));
        let mut b = buf.clone();
        b[HEADER_BYTES] = 0x55;
        assert!(matches!(decode(&b), Err(Malformed::Frames(_))));
        let mut b = buf.clone();
        b[HEADER_BYTES + FRAME_BYTES + 8 + outlet::OPEN.byte] = 2;
        assert!(matches!(
            decode(&b),
            Err(Malformed::Signal {
                name: "outlet_open",
                ..
            })
        ));
        let mut b = buf.clone();
        b[HEADER_BYTES + 8 + inlet::EDGES.byte] = 3;
        assert!(matches!(
            decode(&b),
            Err(Malformed::Signal {
                name: "inlet_edge_count",
                ..
            })
        ));
    }

    #[test]
    fn signals_fit_their_frames_and_do_not_overlap() {
        for f in COMMAND_FRAMES.iter().chain(&SENSOR_FRAMES) {
            let mut used = [false; 64];
            for s in f.signals {
                assert!(s.byte + s.bytes() <= usize::from(f.len), "{} in {}", s.name, f.name);
                for u in &mut used[s.byte..s.byte + s.bytes()] {
                    assert!(!*u, "{} overlaps in {}", s.name, f.name);
                    *u = true;
                }
            }
            assert!(
                [12, 16, 20, 24, 32, 48, 64].contains(&f.len),
                "{} is a CAN FD length",
                f.name
            );
        }
    }
}
