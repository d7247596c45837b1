//! Plain CSV writers for reference runs: snapshots (one row per cell per time), edge
//! trajectories in the observation-record layout, and the mass budget. Floats are written in
//! Rust's shortest round-trip form so a reader recovers the exact values.

use std::io::{self, Write};

use super::edges::EdgeRow;
use super::solution::{MassSample, Snapshot};

/// `t,x,h,u` with one row per cell centre per snapshot.
pub fn write_snapshots_csv<W: Write>(mut w: W, snapshots: &[Snapshot]) -> io::Result<()> {
    writeln!(w, "t,x,h,u")?;
    for s in snapshots {
        for i in 0..s.grid.cells {
            writeln!(w, "{},{},{},{}", s.t, s.grid.centre(i), s.h[i], s.u[i])?;
        }
    }
    Ok(())
}

/// `t,x_front,x_rear,segments`: the outermost wet points (the paper's definition) and the
/// number of wet stretches. A dry row leaves both positions empty (segments = 0); a row
/// with segments > 1 is a fragmented flow.
pub fn write_edges_csv<W: Write>(mut w: W, rows: &[EdgeRow]) -> io::Result<()> {
    writeln!(w, "t,x_front,x_rear,segments")?;
    for r in rows {
        match r.edges.outermost() {
            Some((rear, front)) => {
                writeln!(w, "{},{},{},{}", r.t, front, rear, r.edges.segment_count())?
            }
            None => writeln!(w, "{},,,0", r.t)?,
        }
    }
    Ok(())
}

/// `t,mass,outflow,wall_inflow`, one row per step.
pub fn write_mass_csv<W: Write>(mut w: W, samples: &[MassSample]) -> io::Result<()> {
    writeln!(w, "t,mass,outflow,wall_inflow")?;
    for s in samples {
        writeln!(w, "{},{},{},{}", s.t, s.mass, s.outflow, s.wall_inflow)?;
    }
    Ok(())
}
