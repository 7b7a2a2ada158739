//! The message log (docs/hil.md, "Trace and replay"): one CSV row per ECU period with the sensors
//! the plant sent and the command it applied, and where that command came from. Numbers are
//! written in Rust's shortest round-trip form, so `pdl hil --replay` reads back the very
//! commands and the plant reproduces its trace to the bit.

use std::io::{self, Write};

use pdl_core::control::command::{Command, MAX_EDGES, Timed};
use pdl_core::plant::{SENSOR_NAMES, Sensors};

/// Where a period's command came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Applied {
    /// The ECU's, in time.
    Received,
    /// The last one, held: none came in time, the watchdog has not acted yet.
    Held,
    /// The safe state: the watchdog acted.
    Safe,
}

impl Applied {
    /// Its name in the log.
    pub fn name(self) -> &'static str {
        match self {
            Applied::Received => "received",
            Applied::Held => "held",
            Applied::Safe => "safe",
        }
    }
}

/// The command's columns, in order: the DBC's signal names.
pub const COMMAND_COLUMNS: [&str; 16] = [
    "inlet_current_a",
    "inlet_edge_count",
    "inlet_edge1_t_s",
    "inlet_edge1_current_a",
    "inlet_edge2_t_s",
    "inlet_edge2_current_a",
    "outlet_open",
    "outlet_edge_count",
    "outlet_edge1_t_s",
    "outlet_edge1_open",
    "outlet_edge2_t_s",
    "outlet_edge2_open",
    "motor_torque_request_nm",
    "pump_on",
    "pw_estimate_pa",
    "releasing",
];

/// The log's columns, in order: `seq`, `applied`, the sensors ([`SENSOR_NAMES`]), the command.
pub fn columns() -> Vec<&'static str> {
    ["seq", "applied"]
        .into_iter()
        .chain(SENSOR_NAMES)
        .chain(COMMAND_COLUMNS)
        .collect()
}

/// Index of the first command column.
const COMMAND_AT: usize = 2 + SENSOR_NAMES.len();

/// Write the header line.
pub fn write_header(out: &mut dyn Write) -> io::Result<()> {
    writeln!(out, "{}", columns().join(","))
}

fn edges<T: Copy + PartialEq>(t: &Timed<T>, zero: T) -> [(f64, T); MAX_EDGES] {
    let mut e = [(0.0, zero); MAX_EDGES];
    e[..t.count].copy_from_slice(t.edges());
    e
}

/// Write one period's row.
pub fn write_row(out: &mut dyn Write, seq: u64, s: &Sensors, c: &Command, applied: Applied) -> io::Result<()> {
    let b = |v: bool| u8::from(v);
    let ie = edges(&c.inlet_current_a, 0.0);
    let oe = edges(&c.outlet_open, false);
    write!(out, "{seq},{}", applied.name())?;
    for v in s.values() {
        write!(out, ",{v}")?;
    }
    writeln!(
        out,
        ",{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
        c.inlet_current_a.level,
        c.inlet_current_a.count,
        ie[0].0,
        ie[0].1,
        ie[1].0,
        ie[1].1,
        b(c.outlet_open.level),
        c.outlet_open.count,
        oe[0].0,
        b(oe[0].1),
        oe[1].0,
        b(oe[1].1),
        c.torque_request_nm,
        b(c.pump_on),
        c.pw_estimate_pa,
        b(c.releasing),
    )
}

/// The commands of a log, in sample order from 0: each row checked (its line and column named
/// in the error), the sample indices consecutive.
pub fn read_commands(text: &str) -> Result<Vec<Command>, String> {
    let mut lines = text.lines().enumerate();
    let (_, header) = lines.next().ok_or("the message log is empty")?;
    let names: Vec<&str> = header.trim().split(',').collect();
    let expected = columns();
    if names != expected {
        return Err(format!(
            "line 1: not a pdl message log (its header must be `{}`)",
            pdl_core::error::echo(&expected.join(","))
        ));
    }
    let mut commands = Vec::new();
    for (i, line) in lines {
        let n = i + 1;
        if line.trim().is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.trim().split(',').collect();
        if cells.len() != expected.len() {
            return Err(format!(
                "line {n}: {} fields, the log has {}",
                cells.len(),
                expected.len()
            ));
        }
        let num = |j: usize| -> Result<f64, String> {
            cells[j].parse::<f64>().map_err(|_| {
                format!(
                    "line {n}, column {}: `{}` is not a number",
                    expected[j],
                    pdl_core::error::echo(cells[j])
                )
            })
        };
        let small = |j: usize, max: usize| -> Result<usize, String> {
            match cells[j].parse::<usize>() {
                Ok(v) if v <= max => Ok(v),
                _ => Err(format!(
                    "line {n}, column {}: `{}` must be an integer from 0 to {max}",
                    expected[j],
                    pdl_core::error::echo(cells[j])
                )),
            }
        };
        let seq = cells[0].parse::<u64>().map_err(|_| {
            format!(
                "line {n}, column seq: `{}` is not a sample index",
                pdl_core::error::echo(cells[0])
            )
        })?;
        if seq != commands.len() as u64 {
            return Err(format!(
                "line {n}: sample {seq} where sample {} was due",
                commands.len()
            ));
        }
        let c = COMMAND_AT;
        let mut inlet = Timed::steady(num(c)?);
        for k in 0..small(c + 1, MAX_EDGES)? {
            inlet.push(num(c + 2 + 2 * k)?, num(c + 3 + 2 * k)?);
        }
        let o = c + 6;
        let mut outlet = Timed::steady(small(o, 1)? == 1);
        for k in 0..small(o + 1, MAX_EDGES)? {
            outlet.push(num(o + 2 + 2 * k)?, small(o + 3 + 2 * k, 1)? == 1);
        }
        commands.push(Command {
            inlet_current_a: inlet,
            outlet_open: outlet,
            torque_request_nm: num(o + 6)?,
            pump_on: small(o + 7, 1)? == 1,
            pw_estimate_pa: num(o + 8)?,
            releasing: small(o + 9, 1)? == 1,
        });
    }
    if commands.is_empty() {
        return Err("the message log has no rows".to_string());
    }
    Ok(commands)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_row_reads_back_to_the_bit() {
        let s = pdl_core::plant::initial_sensors(&pdl_core::Params::default(), true);
        let mut c = Command::SAFE;
        c.inlet_current_a = Timed::steady(0.1 + 0.2);
        c.inlet_current_a.push(0.0004, 1.0 / 3.0);
        c.outlet_open.push(0.0002, true);
        c.torque_request_nm = std::f64::consts::PI;
        let mut out = Vec::new();
        write_header(&mut out).unwrap();
        write_row(&mut out, 0, &s, &c, Applied::Received).unwrap();
        write_row(&mut out, 1, &s, &Command::SAFE, Applied::Safe).unwrap();
        let back = read_commands(std::str::from_utf8(&out).unwrap()).unwrap();
        assert_eq!(format!("{:?}", back), format!("{:?}", vec![c, Command::SAFE]));
        let text = String::from_utf8(out).unwrap().replace("\n1,", "\n2,");
        assert!(read_commands(&text).unwrap_err().contains("sample 2 where sample 1"));
    }
}
