//! The protocol's frames as a DBC file (docs/hil.md), written from the same signal table the
//! codec reads (`protocol.rs`), so the two cannot differ: `docs/pdl-hil.dbc` is this text, and a
//! test keeps it so. `cantools` and Vector's tools read it; its frames are CAN FD
//! (`VFrameFormat` 14), its doubles IEEE (`SIG_VALTYPE_` 2).

use std::fmt::Write;

use crate::protocol::{COMMAND_FRAMES, Encoding, Frame, SENSOR_FRAMES, VERSION};

/// The DBC text of protocol version [`VERSION`].
pub fn dbc() -> String {
    let frames: Vec<&Frame> = COMMAND_FRAMES.iter().chain(SENSOR_FRAMES.iter()).collect();
    let mut s = String::new();
    let _ = writeln!(s, "VERSION \"pdl-hil {VERSION}\"\n");
    s.push_str("NS_ :\n    CM_\n    BA_DEF_\n    BA_\n    BA_DEF_DEF_\n    SIG_VALTYPE_\n\n");
    s.push_str("BS_:\n\nBU_: ECU PLANT\n\n");
    for f in &frames {
        let receiver = if f.sender == "ECU" { "PLANT" } else { "ECU" };
        let _ = writeln!(s, "BO_ {} {}: {} {}", f.id, f.name, f.len, f.sender);
        for sig in f.signals {
            let (bits, sign) = match sig.encoding {
                Encoding::Double => (64, '-'),
                Encoding::Flag | Encoding::Count => (8, '+'),
            };
            let _ = writeln!(
                s,
                " SG_ {} : {}|{}@1{} (1,0) [{}|{}] \"{}\" {}",
                sig.name,
                sig.byte * 8,
                bits,
                sign,
                sig.min,
                sig.max,
                sig.unit,
                receiver
            );
        }
        s.push('\n');
    }
    for f in &frames {
        let _ = writeln!(s, "CM_ BO_ {} \"{}\";", f.id, f.comment);
        for sig in f.signals {
            let _ = writeln!(s, "CM_ SG_ {} {} \"{}\";", f.id, sig.name, sig.comment);
        }
    }
    s.push_str(
        "BA_DEF_ BO_ \"VFrameFormat\" ENUM \"StandardCAN\",\"ExtendedCAN\",\"reserved\",\"J1939PG\",\"reserved\",\
         \"reserved\",\"reserved\",\"reserved\",\"reserved\",\"reserved\",\"reserved\",\"reserved\",\"reserved\",\
         \"reserved\",\"StandardCAN_FD\",\"ExtendedCAN_FD\";\n",
    );
    s.push_str("BA_DEF_ \"BusType\" STRING ;\n");
    s.push_str("BA_DEF_DEF_ \"VFrameFormat\" \"StandardCAN\";\n");
    s.push_str("BA_DEF_DEF_ \"BusType\" \"CAN FD\";\n");
    s.push_str("BA_ \"BusType\" \"CAN FD\";\n");
    for f in &frames {
        let _ = writeln!(s, "BA_ \"VFrameFormat\" BO_ {} 14;", f.id);
    }
    s.push('\n');
    for f in &frames {
        for sig in f.signals.iter().filter(|g| g.encoding == Encoding::Double) {
            let _ = writeln!(s, "SIG_VALTYPE_ {} {} : 2;", f.id, sig.name);
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use crate::protocol::{COMMAND_FRAMES, SENSOR_FRAMES};

    /// docs/hil.md names every frame and every signal of the protocol.
    #[test]
    fn the_protocol_document_names_every_frame_and_signal() {
        let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/hil.md")).unwrap();
        for f in COMMAND_FRAMES.iter().chain(&SENSOR_FRAMES) {
            assert!(
                doc.contains(&format!("`{}` | {:#x} | {}", f.name, f.id, f.len)),
                "{}",
                f.name
            );
            for s in f.signals {
                assert!(doc.contains(&format!("`{}`", s.name)), "{} of {}", s.name, f.name);
            }
        }
    }

    /// `docs/pdl-hil.dbc` is the generated text (`PDL_BLESS=1` rewrites it).
    #[test]
    fn the_dbc_in_the_repository_is_the_protocol() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/pdl-hil.dbc");
        let text = super::dbc();
        if std::env::var_os("PDL_BLESS").is_some() {
            std::fs::write(path, &text).unwrap();
        }
        let file = std::fs::read_to_string(path).unwrap_or_default();
        assert!(
            file == text,
            "docs/pdl-hil.dbc is out of date with the protocol; run `PDL_BLESS=1 cargo test -p pdl-hil` and commit it"
        );
    }
}
