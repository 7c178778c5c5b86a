//! The replay CSV: a header and one row per output estimate. The first 29 columns are fixed
//! (docs/replay.md); yaw is in (−180, 180] degrees; `sd_*` are 1-σ from the filter covariance, the
//! attitude ones as roll/pitch/yaw σ (the NED attitude-error covariance mapped to Euler angles).

use crate::estimate::{AidKind, Estimate};
use crate::link::encode::euler_covariance;
use crate::report::decimal::{push_exp, push_fixed};
use std::io::{self, Write};

pub const HEADER: &str = "time_boot_s,lat_deg,lon_deg,alt_msl_m,vn_mps,ve_mps,vd_mps,roll_deg,pitch_deg,yaw_deg,qw,qx,qy,qz,gyro_bias_x_rps,gyro_bias_y_rps,gyro_bias_z_rps,accel_bias_x_mps2,accel_bias_y_mps2,accel_bias_z_mps2,sd_north_m,sd_east_m,sd_down_m,sd_vn_mps,sd_ve_mps,sd_vd_mps,sd_roll_deg,sd_pitch_deg,sd_yaw_deg,pos_n_m,pos_e_m,pos_d_m,gps_pos_ratio,gps_vel_ratio,baro_ratio,mag_ratio,gps_glitch";

pub struct CsvWriter<W: Write> {
    out: W,
    /// One row, reused: no allocation per row.
    line: Vec<u8>,
}

impl<W: Write> CsvWriter<W> {
    pub fn new(mut out: W) -> io::Result<Self> {
        writeln!(out, "{HEADER}")?;
        Ok(Self {
            out,
            line: Vec::with_capacity(512),
        })
    }

    pub fn write(&mut self, e: &Estimate) -> io::Result<()> {
        let (roll, pitch, yaw) = e.euler_rad();
        let q = e.q_nb.quaternion();
        let sd = e.sd();
        let esd = euler_covariance(e)
            .map(|c| [c[(0, 0)], c[(1, 1)], c[(2, 2)]].map(|v| v.max(0.0).sqrt().to_degrees()))
            .unwrap_or([f64::NAN; 3]);
        let ratio = |k: AidKind| e.aid_status(k).test_ratio;
        // (value, decimals) per column, in HEADER order; `None` decimals = `{:.3e}`.
        let cols: [(f64, Option<usize>); 36] = [
            (e.t_us as f64 * 1e-6, Some(6)),
            (e.lat_rad.to_degrees(), Some(9)),
            (e.lon_rad.to_degrees(), Some(9)),
            (e.alt_msl_m, Some(4)),
            (e.vel_ned_mps.x, Some(5)),
            (e.vel_ned_mps.y, Some(5)),
            (e.vel_ned_mps.z, Some(5)),
            (roll.to_degrees(), Some(5)),
            (pitch.to_degrees(), Some(5)),
            (yaw.to_degrees(), Some(5)),
            (q.w, Some(8)),
            (q.i, Some(8)),
            (q.j, Some(8)),
            (q.k, Some(8)),
            (e.gyro_bias_rps.x, None),
            (e.gyro_bias_rps.y, None),
            (e.gyro_bias_rps.z, None),
            (e.accel_bias_mps2.x, None),
            (e.accel_bias_mps2.y, None),
            (e.accel_bias_mps2.z, None),
            (sd[0], Some(4)),
            (sd[1], Some(4)),
            (sd[2], Some(4)),
            (sd[3], Some(5)),
            (sd[4], Some(5)),
            (sd[5], Some(5)),
            (esd[0], Some(5)),
            (esd[1], Some(5)),
            (esd[2], Some(5)),
            (e.pos_ned_m.x, Some(4)),
            (e.pos_ned_m.y, Some(4)),
            (e.pos_ned_m.z, Some(4)),
            (ratio(AidKind::GpsPos), Some(4)),
            (ratio(AidKind::GpsVel), Some(4)),
            (ratio(AidKind::Baro), Some(4)),
            (ratio(AidKind::Mag), Some(4)),
        ];
        let line = &mut self.line;
        line.clear();
        for (v, prec) in cols {
            match prec {
                Some(p) => push_fixed(line, v, p),
                None => push_exp(line, v, 3),
            }
            line.push(b',');
        }
        line.extend_from_slice(if e.health.gps_glitch { b"1\n" } else { b"0\n" });
        self.out.write_all(line)
    }

    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }
}
