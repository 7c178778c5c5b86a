//! MAVLink covariance array layouts.
//!
//! MAVLink messages carry covariances either as the row-major upper-right triangle of an n × n matrix
//! (ODOMETRY `pose_covariance`/`velocity_covariance` 6 × 6 → 21 values, LOCAL_POSITION_NED_COV 9 × 9 →
//! 45) or as the full row-major matrix (ATTITUDE_QUATERNION_COV 3 × 3 → 9, GLOBAL_POSITION_INT_COV
//! 6 × 6 → 36). In both, a NaN first element means "unknown" (common.xml field definitions).

use nalgebra::DMatrix;

/// Index of (i, j), j ≥ i, in the row-major upper triangle of an n × n matrix:
/// row i starts after n + (n − 1) + … + (n − i + 1) = i·n − i(i − 1)/2 entries.
pub fn upper_index(n: usize, i: usize, j: usize) -> usize {
    i * n - i * i.saturating_sub(1) / 2 + (j - i)
}

/// Row-major upper triangle of the square matrix `m`, as f32, into `out` (length n(n + 1)/2).
pub fn pack_upper(m: &DMatrix<f64>, out: &mut [f32]) {
    let n = m.nrows();
    for i in 0..n {
        for j in i..n {
            out[upper_index(n, i, j)] = m[(i, j)] as f32;
        }
    }
}

/// Full row-major copy of the square matrix `m`, as f32, into `out` (length n²).
pub fn pack_full(m: &DMatrix<f64>, out: &mut [f32]) {
    let n = m.nrows();
    for i in 0..n {
        for j in 0..n {
            out[i * n + j] = m[(i, j)] as f32;
        }
    }
}

/// The symmetric n × n matrix whose row-major upper triangle is `packed`.
pub fn unpack_upper(n: usize, packed: &[f32]) -> DMatrix<f64> {
    DMatrix::from_fn(n, n, |i, j| {
        let (a, b) = if i <= j { (i, j) } else { (j, i) };
        f64::from(packed[upper_index(n, a, b)])
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn indices_walk_the_triangle_in_order() {
        let n = 6;
        let mut k = 0;
        for i in 0..n {
            for j in i..n {
                assert_eq!(upper_index(n, i, j), k);
                k += 1;
            }
        }
        assert_eq!(k, 21);
        assert_eq!(upper_index(9, 8, 8), 44);
    }

    #[test]
    fn pack_unpack_round_trip() {
        let m = DMatrix::from_fn(4, 4, |i, j| (i.min(j) * 10 + i.max(j)) as f64);
        let mut packed = [0.0_f32; 10];
        pack_upper(&m, &mut packed);
        assert_eq!(unpack_upper(4, &packed), m);
    }
}
