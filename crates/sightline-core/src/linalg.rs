//! A small linear solver: the normal equations of calibration's fits and the simulator's
//! own least squares.

/// The solution x of the linear system `a` x = `b` (normal equations, small and
/// symmetric), by Gaussian elimination with partial pivoting; `None` where `a` is
/// singular (a regressor that never varied).
#[must_use]
pub fn solve<const N: usize>(a: [[f64; N]; N], b: [f64; N]) -> Option<[f64; N]> {
    let x = solve_dyn(a.iter().map(|r| r.to_vec()).collect(), b.to_vec())?;
    x.try_into().ok()
}

/// [`solve`] for a system whose size is known only at run time (rows of `a`, each as
/// long as `b`).
#[must_use]
pub fn solve_dyn(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Option<Vec<f64>> {
    let n = b.len();
    if a.len() != n || a.iter().any(|r| r.len() != n) {
        return None;
    }
    let scale = a.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    for col in 0..n {
        let pivot = (col..n).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[pivot][col].abs() <= 1e-12 * scale || a[pivot][col].is_nan() {
            return None;
        }
        a.swap(col, pivot);
        b.swap(col, pivot);
        let top = a[col].clone();
        for row in col + 1..n {
            let f = a[row][col] / top[col];
            for (v, t) in a[row].iter_mut().zip(&top).skip(col) {
                *v -= f * t;
            }
            b[row] -= f * b[col];
        }
    }
    let mut x = vec![0.0; n];
    for row in (0..n).rev() {
        let rest: f64 = (row + 1..n).map(|k| a[row][k] * x[k]).sum();
        x[row] = (b[row] - rest) / a[row][row];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

#[cfg(test)]
mod tests {
    #[test]
    fn solve_gives_the_solution_and_refuses_a_singular_system() {
        let a = [[4.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 2.0]];
        let x = [1.0, -2.0, 0.5];
        let b: [f64; 3] = std::array::from_fn(|i| (0..3).map(|j| a[i][j] * x[j]).sum());
        let got = super::solve(a, b).expect("regular");
        for (g, w) in got.iter().zip(&x) {
            assert!((g - w).abs() < 1e-12, "{got:?}");
        }
        assert_eq!(super::solve([[1.0, 2.0], [2.0, 4.0]], [1.0, 2.0]), None);
        assert_eq!(super::solve([[f64::NAN, 0.0], [0.0, 1.0]], [1.0, 2.0]), None);
    }
}
