//! The last check before a sample leaves a decoder: every field the estimator reads is finite.
//! Format-free (any log format's decoder uses it).

use nalgebra::{UnitQuaternion, Vector3};

use crate::sample::{GpsVelocity, SampleData};

fn finite3(v: &Vector3<f64>) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn finite_q(q: &UnitQuaternion<f64>) -> bool {
    q.coords.iter().all(|x| x.is_finite())
}

/// Every field the estimator reads is finite (truth may carry NaN altitude/velocity when unknown).
pub fn sample_is_finite(data: &SampleData) -> bool {
    let opt = |x: Option<f64>| x.is_none_or(f64::is_finite);
    match data {
        SampleData::Imu(i) => {
            finite3(&i.gyro_rps) && finite3(&i.accel_mps2) && opt(i.temperature_c)
        }
        SampleData::Mag(m) => finite3(&m.field_gauss),
        SampleData::Gps(g) => {
            let vel_ok = match g.velocity {
                GpsVelocity::Ned(v) => finite3(&v),
                GpsVelocity::SpeedCourse {
                    speed_mps,
                    course_rad,
                } => speed_mps.is_finite() && course_rad.is_finite(),
                GpsVelocity::None => true,
            };
            g.lat_rad.is_finite()
                && g.lon_rad.is_finite()
                && g.alt_msl_m.is_finite()
                && vel_ok
                && opt(g.h_acc_m)
                && opt(g.v_acc_m)
                && opt(g.vel_acc_mps)
        }
        SampleData::Baro(b) => b.pressure_pa.is_finite() && opt(b.temperature_c),
        SampleData::Attitude(a) => finite_q(&a.q_nb) && finite3(&a.rates_rps),
        SampleData::AutopilotPosition(p) => {
            p.lat_rad.is_finite()
                && p.lon_rad.is_finite()
                && p.alt_msl_m.is_finite()
                && finite3(&p.vel_ned_mps)
        }
        SampleData::Vision(v) => finite3(&v.pos_ned_m) && finite3(&v.sigma_m),
        SampleData::Flow(f) => {
            f.integration_s.is_finite()
                && f.flow_rad.iter().chain(&f.gyro_rad).all(|x| x.is_finite())
                && opt(f.distance_m)
        }
        SampleData::Range(r) => r.range_m.is_finite() && r.sigma_m.is_finite(),
        SampleData::Odometry(o) => finite3(&o.vel_body_mps) && o.sigma_mps.is_finite(),
        SampleData::WheelSpeed(w) => w.speed_mps.is_finite() && w.sigma_mps.is_finite(),
        SampleData::Airspeed(a) => a.diff_pressure_pa.is_finite(),
        SampleData::Truth(t) => t.lat_rad.is_finite() && t.lon_rad.is_finite() && finite_q(&t.q_nb),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sample::{Baro, Truth};

    #[test]
    fn nan_is_rejected_but_truth_may_lack_altitude() {
        let baro = |p: f64| {
            SampleData::Baro(Baro {
                pressure_pa: p,
                temperature_c: None,
                age_us: 0,
            })
        };
        assert!(sample_is_finite(&baro(101_325.0)));
        assert!(!sample_is_finite(&baro(f64::NAN)));
        assert!(!sample_is_finite(&baro(f64::INFINITY)));
        // SIMSTATE has no altitude or velocity: NaN there is "unknown", not an error.
        let t = Truth {
            lat_rad: 0.1,
            lon_rad: 0.2,
            alt_msl_m: f64::NAN,
            vel_ned_mps: Vector3::repeat(f64::NAN),
            q_nb: UnitQuaternion::identity(),
            rates_rps: Vector3::zeros(),
            stamped_by_receipt: true,
        };
        assert!(sample_is_finite(&SampleData::Truth(t)));
    }
}
