//! The valve trajectory as CSV: the columns of [`pdl_core::trace::ValveTrace`], one row per
//! sample and per event, formatted after the run so its `wall_s` measures the simulation only.

use std::io::Write;

use pdl_core::trace::ValveColumns;

/// Column names, in order.
pub const HEADER: &str = "t_s,x_mm,v_mm_s,pm_mpa,pw_mpa,dp_mpa,q_cm3_s,i_ma,mode";

/// Write the rows, each prefixed by `case,` when `case` is given.
pub fn write_rows<W: Write>(c: &ValveColumns, out: &mut W, case: Option<&str>) -> std::io::Result<()> {
    let prefix = case.map(|c| format!("{c},")).unwrap_or_default();
    for k in 0..c.t_s.len() {
        writeln!(
            out,
            "{prefix}{},{},{},{},{},{},{},{},{}",
            c.t_s[k], c.x_mm[k], c.v_mm_s[k], c.pm_mpa[k], c.pw_mpa[k], c.dp_mpa[k], c.q_cm3_s[k], c.i_ma[k], c.mode[k]
        )?;
    }
    Ok(())
}
