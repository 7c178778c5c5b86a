//! The replay CSV: a header and one row per output estimate. The first 29 columns are fixed
//! (docs/replay.md); yaw is in (−180, 180] degrees; `sd_*` are 1-σ from the filter covariance, the
//! attitude ones as roll/pitch/yaw σ (the NED attitude-error covariance mapped to Euler angles).

use crate::estimate::{AidKind, Estimate};
use crate::link::encode::euler_covariance_at;
use crate::report::decimal::Line;
use std::io::{self, Write};

pub const HEADER: &str = "time_boot_s,lat_deg,lon_deg,alt_msl_m,vn_mps,ve_mps,vd_mps,roll_deg,pitch_deg,yaw_deg,qw,qx,qy,qz,gyro_bias_x_rps,gyro_bias_y_rps,gyro_bias_z_rps,accel_bias_x_mps2,accel_bias_y_mps2,accel_bias_z_mps2,sd_north_m,sd_east_m,sd_down_m,sd_vn_mps,sd_ve_mps,sd_vd_mps,sd_roll_deg,sd_pitch_deg,sd_yaw_deg,pos_n_m,pos_e_m,pos_d_m,gps_pos_ratio,gps_vel_ratio,baro_ratio,mag_ratio,gps_glitch";

pub struct CsvWriter<W: Write> {
    out: W,
    /// One row, reused: no allocation per row.
    line: Line,
}

impl<W: Write> CsvWriter<W> {
    pub fn new(mut out: W) -> io::Result<Self> {
        writeln!(out, "{HEADER}")?;
        Ok(Self {
            out,
            line: Line::new(),
        })
    }

    pub fn write(&mut self, e: &Estimate) -> io::Result<()> {
        self.write_with_euler(e, e.euler_rad())
    }

    /// [`Self::write`] with the estimate's Euler angles ([`Estimate::euler_rad`]) already known.
    pub fn write_with_euler(&mut self, e: &Estimate, euler: (f64, f64, f64)) -> io::Result<()> {
        let (roll, pitch, yaw) = euler;
        let q = e.q_nb.quaternion();
        let sd = e.sd();
        let esd = euler_covariance_at(e, euler)
            .map(|c| [c[(0, 0)], c[(1, 1)], c[(2, 2)]].map(|v| v.max(0.0).sqrt().to_degrees()))
            .unwrap_or([f64::NAN; 3]);
        let ratio = |k: AidKind| e.aid_status(k).test_ratio;
        let line = &mut self.line;
        line.clear();
        // One column, in HEADER order: `{:.P}` fixed, or `{:.3e}`.
        fn fixed<const P: usize>(line: &mut Line, v: f64) {
            line.fixed_then::<P>(v, b',');
        }
        fn exp3(line: &mut Line, v: f64) {
            line.exp_then::<3>(v, b',');
        }
        fixed::<6>(line, e.t_us as f64 * 1e-6);
        fixed::<9>(line, e.lat_rad.to_degrees());
        fixed::<9>(line, e.lon_rad.to_degrees());
        fixed::<4>(line, e.alt_msl_m);
        for v in e.vel_ned_mps.iter() {
            fixed::<5>(line, *v);
        }
        for v in [roll, pitch, yaw] {
            fixed::<5>(line, v.to_degrees());
        }
        for v in [q.w, q.i, q.j, q.k] {
            fixed::<8>(line, v);
        }
        for v in e.gyro_bias_rps.iter().chain(e.accel_bias_mps2.iter()) {
            exp3(line, *v);
        }
        for v in &sd[..3] {
            fixed::<4>(line, *v);
        }
        for v in &sd[3..6] {
            fixed::<5>(line, *v);
        }
        for v in esd {
            fixed::<5>(line, v);
        }
        for v in e.pos_ned_m.iter() {
            fixed::<4>(line, *v);
        }
        for k in [
            AidKind::GpsPos,
            AidKind::GpsVel,
            AidKind::Baro,
            AidKind::Mag,
        ] {
            fixed::<4>(line, ratio(k));
        }
        line.extend(if e.health.gps_glitch { b"1\n" } else { b"0\n" });
        self.out.write_all(line.as_bytes())
    }

    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }
}
