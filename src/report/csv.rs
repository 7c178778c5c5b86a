//! The replay CSV: a header and one row per output estimate. The first 29 columns are fixed
//! (docs/replay.md); yaw is in (−180, 180] degrees; `sd_*` are 1-σ from the filter covariance, the
//! attitude ones as roll/pitch/yaw σ (the NED attitude-error covariance mapped to Euler angles).

use crate::estimate::{AidKind, Estimate};
use crate::link::encode::euler_covariance;
use std::io::{self, Write};

pub const HEADER: &str = "time_boot_s,lat_deg,lon_deg,alt_msl_m,vn_mps,ve_mps,vd_mps,roll_deg,pitch_deg,yaw_deg,qw,qx,qy,qz,gyro_bias_x_rps,gyro_bias_y_rps,gyro_bias_z_rps,accel_bias_x_mps2,accel_bias_y_mps2,accel_bias_z_mps2,sd_north_m,sd_east_m,sd_down_m,sd_vn_mps,sd_ve_mps,sd_vd_mps,sd_roll_deg,sd_pitch_deg,sd_yaw_deg,pos_n_m,pos_e_m,pos_d_m,gps_pos_ratio,gps_vel_ratio,baro_ratio,mag_ratio,gps_glitch";

pub struct CsvWriter<W: Write> {
    out: W,
}

impl<W: Write> CsvWriter<W> {
    pub fn new(mut out: W) -> io::Result<Self> {
        writeln!(out, "{HEADER}")?;
        Ok(Self { out })
    }

    pub fn write(&mut self, e: &Estimate) -> io::Result<()> {
        let (roll, pitch, yaw) = e.euler_rad();
        let q = e.q_nb.quaternion();
        let sd = e.sd();
        let esd = euler_covariance(e)
            .map(|c| [c[(0, 0)], c[(1, 1)], c[(2, 2)]].map(|v| v.max(0.0).sqrt().to_degrees()))
            .unwrap_or([f64::NAN; 3]);
        let ratio = |k: AidKind| e.aid_status(k).test_ratio;
        writeln!(
            self.out,
            "{:.6},{:.9},{:.9},{:.4},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.8},{:.8},{:.8},{:.8},{:.3e},{:.3e},{:.3e},{:.3e},{:.3e},{:.3e},{:.4},{:.4},{:.4},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{}",
            e.t_us as f64 * 1e-6,
            e.lat_rad.to_degrees(),
            e.lon_rad.to_degrees(),
            e.alt_msl_m,
            e.vel_ned_mps.x,
            e.vel_ned_mps.y,
            e.vel_ned_mps.z,
            roll.to_degrees(),
            pitch.to_degrees(),
            yaw.to_degrees(),
            q.w,
            q.i,
            q.j,
            q.k,
            e.gyro_bias_rps.x,
            e.gyro_bias_rps.y,
            e.gyro_bias_rps.z,
            e.accel_bias_mps2.x,
            e.accel_bias_mps2.y,
            e.accel_bias_mps2.z,
            sd[0],
            sd[1],
            sd[2],
            sd[3],
            sd[4],
            sd[5],
            esd[0],
            esd[1],
            esd[2],
            e.pos_ned_m.x,
            e.pos_ned_m.y,
            e.pos_ned_m.z,
            ratio(AidKind::GpsPos),
            ratio(AidKind::GpsVel),
            ratio(AidKind::Baro),
            ratio(AidKind::Mag),
            e.health.gps_glitch as u8,
        )
    }

    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }
}
