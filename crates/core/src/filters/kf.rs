//! Small dense linear algebra for the Kalman filters (GUO, LIG) and the TRIAD they share.
//!
//! Fixed-size row-major arrays; sizes are at most 6, so plain loops beat any library here.

use super::{cross, quat_from_rows, unit};
use crate::quat::Quat;

pub type Mat<const R: usize, const C: usize> = [[f64; C]; R];

pub fn identity<const N: usize>() -> Mat<N, N> {
    let mut m = [[0.0; N]; N];
    for (i, row) in m.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    m
}

pub fn matmul<const R: usize, const K: usize, const C: usize>(a: &Mat<R, K>, b: &Mat<K, C>) -> Mat<R, C> {
    let mut out = [[0.0; C]; R];
    for i in 0..R {
        for k in 0..K {
            let aik = a[i][k];
            for j in 0..C {
                out[i][j] += aik * b[k][j];
            }
        }
    }
    out
}

pub fn transpose<const R: usize, const C: usize>(a: &Mat<R, C>) -> Mat<C, R> {
    let mut out = [[0.0; R]; C];
    for i in 0..R {
        for j in 0..C {
            out[j][i] = a[i][j];
        }
    }
    out
}

pub fn matvec<const R: usize, const C: usize>(a: &Mat<R, C>, x: &[f64; C]) -> [f64; R] {
    let mut out = [0.0; R];
    for i in 0..R {
        out[i] = (0..C).map(|j| a[i][j] * x[j]).sum();
    }
    out
}

pub fn add<const R: usize, const C: usize>(a: &Mat<R, C>, b: &Mat<R, C>) -> Mat<R, C> {
    let mut out = *a;
    for i in 0..R {
        for j in 0..C {
            out[i][j] += b[i][j];
        }
    }
    out
}

/// `a·b·aᵀ`, the covariance propagation.
pub fn sandwich<const R: usize, const C: usize>(a: &Mat<R, C>, b: &Mat<C, C>) -> Mat<R, R> {
    matmul(&matmul(a, b), &transpose(a))
}

/// `(a + aᵀ)/2`: keeps covariances symmetric against rounding.
pub fn symmetrize<const N: usize>(a: &Mat<N, N>) -> Mat<N, N> {
    let mut out = *a;
    for i in 0..N {
        for j in 0..i {
            let v = 0.5 * (a[i][j] + a[j][i]);
            out[i][j] = v;
            out[j][i] = v;
        }
    }
    out
}

/// Solves `s·x = b` for symmetric positive definite `s` (Cholesky); `None` if `s` is not.
#[allow(clippy::needless_range_loop)] // index loops read like the textbook recurrences
pub fn spd_solve<const N: usize, const M: usize>(s: &Mat<N, N>, b: &Mat<N, M>) -> Option<Mat<N, M>> {
    let mut l = [[0.0; N]; N];
    for i in 0..N {
        for j in 0..=i {
            let sum: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
            if i == j {
                let d = s[i][i] - sum;
                if !(d > 0.0 && d.is_finite()) {
                    return None;
                }
                l[i][i] = d.sqrt();
            } else {
                l[i][j] = (s[i][j] - sum) / l[j][j];
            }
        }
    }
    let mut x = *b;
    for c in 0..M {
        for i in 0..N {
            let sum: f64 = (0..i).map(|k| l[i][k] * x[k][c]).sum();
            x[i][c] = (x[i][c] - sum) / l[i][i];
        }
        for i in (0..N).rev() {
            let sum: f64 = (i + 1..N).map(|k| l[k][i] * x[k][c]).sum();
            x[i][c] = (x[i][c] - sum) / l[i][i];
        }
    }
    Some(x)
}

/// Sensor-to-ENU from an "up" vector (the accelerometer at rest) and the magnetic field, both
/// in sensor coordinates: east = mag × up, north = up × east. `None` when either is zero or
/// they are parallel. Exact whenever the field's angle to vertical is the one measured, which is
/// what a reference built from `up·mag` (no dip angle) gives.
pub fn triad(up: &[f64; 3], mag: &[f64; 3]) -> Option<Quat> {
    let up = unit(up)?;
    let east = unit(&cross(mag, &up))?;
    let north = cross(&up, &east);
    Some(quat_from_rows(&[east, north, up]))
}

/// Rotation matrix of a unit quaternion (maps sensor to earth coordinates).
pub fn rotation(q: &Quat) -> Mat<3, 3> {
    let [w, x, y, z] = *q;
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spd_solve_inverts() {
        let s = [[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]];
        let x = spd_solve(&s, &identity::<3>()).unwrap();
        let p = matmul(&s, &x);
        for (i, row) in p.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                assert!((v - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
        assert!(spd_solve(&[[1.0, 2.0], [2.0, 1.0]], &identity::<2>()).is_none());
    }
}
