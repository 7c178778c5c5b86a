//! The last check before a sample leaves a decoder: every field the estimator reads is finite.
//! Format-free (any log format's decoder uses it).

use nalgebra::Vector3;

use crate::sample::{GpsVelocity, SampleData};

/// All of `xs` are finite, without a branch per value: x · 0 is ±0 for a finite x and NaN for
/// ±∞ or NaN (IEEE 754-2019 §6.1–6.2, §7.2: 0 · ∞ and any operation on NaN give NaN), and a sum
/// of ±0s is ±0 (= 0) while a NaN anywhere makes the sum NaN.
#[inline]
fn all_finite<const N: usize>(xs: [f64; N]) -> bool {
    xs.iter().fold(0.0, |s, &x| s + x * 0.0) == 0.0
}

fn finite3(v: &Vector3<f64>) -> bool {
    all_finite([v.x, v.y, v.z])
}

/// Every field the estimator reads is finite (truth may carry NaN altitude/velocity when unknown).
#[inline(always)]
pub fn sample_is_finite(data: &SampleData) -> bool {
    let opt = |x: Option<f64>| x.is_none_or(f64::is_finite);
    match data {
        SampleData::Imu(i) => {
            let (g, a) = (&i.gyro_rps, &i.accel_mps2);
            all_finite([g.x, g.y, g.z, a.x, a.y, a.z, i.temperature_c.unwrap_or(0.0)])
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
        SampleData::Attitude(a) => {
            let (q, r) = (&a.q_nb.coords, &a.rates_rps);
            all_finite([q.x, q.y, q.z, q.w, r.x, r.y, r.z])
        }
        SampleData::AutopilotPosition(p) => {
            let v = &p.vel_ned_mps;
            all_finite([p.lat_rad, p.lon_rad, p.alt_msl_m, v.x, v.y, v.z])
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
        SampleData::Truth(t) => {
            let q = &t.q_nb.coords;
            all_finite([t.lat_rad, t.lon_rad, q.x, q.y, q.z, q.w])
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sample::{Baro, Imu, Truth};
    use nalgebra::UnitQuaternion;

    #[test]
    fn all_finite_agrees_with_is_finite_at_every_place() {
        let odd = [
            0.0,
            -0.0,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            5e-324,
            1.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            -f64::NAN,
        ];
        for &x in &odd {
            for at in 0..7 {
                let mut xs = [1.5, -2.0, 0.0, 1e300, -1e-300, 3.0, 7.0];
                xs[at] = x;
                assert_eq!(all_finite(xs), x.is_finite(), "{x} at {at}");
            }
        }
        // Finite values whose sum would overflow are still finite.
        assert!(all_finite([f64::MAX, f64::MAX, f64::MAX]));
        let imu = |x: f64, t: Option<f64>| {
            SampleData::Imu(Imu {
                gyro_rps: Vector3::new(0.1, x, 0.0),
                accel_mps2: Vector3::new(0.0, 0.0, -9.8),
                temperature_c: t,
                truncated_lsb: None,
            })
        };
        assert!(sample_is_finite(&imu(0.2, None)));
        assert!(sample_is_finite(&imu(0.2, Some(30.0))));
        assert!(!sample_is_finite(&imu(f64::NAN, None)));
        assert!(!sample_is_finite(&imu(0.2, Some(f64::INFINITY))));
    }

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
