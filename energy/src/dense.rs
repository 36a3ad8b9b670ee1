//! Small dense linear algebra on preallocated row-major buffers, allocation-free, for
//! the per-evaluation solves (n ≤ ~40). nalgebra serves the once-per-structure work;
//! its dynamic factorizations allocate, which the step must not.

// Index loops address several arrays (matrices, rows, vectors) at once.
#![allow(clippy::needless_range_loop)]

/// Row-major `rows × cols` matrix in a Vec, reused across evaluations.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Mat {
    /// Rows.
    pub rows: usize,
    /// Columns.
    pub cols: usize,
    /// Entries, row-major.
    pub data: Vec<f64>,
}

impl Mat {
    /// A zero matrix.
    pub fn zeros(rows: usize, cols: usize) -> Self {
        Mat {
            rows,
            cols,
            data: vec![0.0; rows * cols],
        }
    }
    /// Entry (i, j).
    #[inline(always)]
    pub fn at(&self, i: usize, j: usize) -> f64 {
        self.data[i * self.cols + j]
    }
    /// Mutable entry (i, j).
    #[inline(always)]
    pub fn at_mut(&mut self, i: usize, j: usize) -> &mut f64 {
        &mut self.data[i * self.cols + j]
    }
    /// Sets every entry to zero.
    pub fn clear(&mut self) {
        self.data.iter_mut().for_each(|x| *x = 0.0);
    }
}

/// In-place Cholesky factorization `A = L Lᵀ` of the leading `n × n` block of a
/// symmetric positive definite row-major matrix with row stride `stride`; the lower
/// triangle holds L afterwards. Returns false if A is not positive definite (relative to
/// `tol` times its largest diagonal entry).
pub fn cholesky(a: &mut [f64], n: usize, stride: usize, tol: f64) -> bool {
    // Row-by-row (Cholesky–Banachiewicz) on the envelope: the factor keeps each row's
    // leading zeros, so row i only needs the columns from its first non-zero on. A mass
    // matrix whose wheel spins couple to nothing else costs its dense block only.
    let first = |a: &[f64], i: usize| first_nonzero(a, i, stride);
    cholesky_on(a, n, stride, tol, first)
}

/// [`cholesky`] with each row's first column that may be non-zero given by `first`
/// (read before the row is factored).
fn cholesky_on(
    a: &mut [f64],
    n: usize,
    stride: usize,
    tol: f64,
    first: impl Fn(&[f64], usize) -> usize,
) -> bool {
    let mut scale: f64 = 0.0;
    for i in 0..n {
        scale = scale.max(a[i * stride + i].abs());
    }
    let floor = tol * scale.max(f64::MIN_POSITIVE);
    for i in 0..n {
        let fi = first(a, i);
        for j in fi..i {
            let fj = first(a, j);
            let mut s = a[i * stride + j];
            for k in fi.max(fj)..j {
                s -= a[i * stride + k] * a[j * stride + k];
            }
            a[i * stride + j] = s / a[j * stride + j];
        }
        let mut d = a[i * stride + i];
        for k in fi..i {
            let l = a[i * stride + k];
            d -= l * l;
        }
        if !(d > floor) {
            return false;
        }
        a[i * stride + i] = d.sqrt();
    }
    true
}

/// Column of the first non-zero entry of row `i`'s lower triangle (`i` if none before the
/// diagonal). Entries left of it stay zero in the Cholesky factor.
#[inline]
fn first_nonzero(a: &[f64], i: usize, stride: usize) -> usize {
    (0..i).find(|&k| a[i * stride + k] != 0.0).unwrap_or(i)
}

/// Solves `L Lᵀ x = b` in place with the factor of [`cholesky`].
pub fn cholesky_solve(l: &[f64], n: usize, stride: usize, b: &mut [f64]) {
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * stride + k] * b[k];
        }
        b[i] = s / l[i * stride + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[k * stride + i] * b[k];
        }
        b[i] = s / l[i * stride + i];
    }
}

/// Where a Cholesky factor of [`cholesky`] can be non-zero: row `i` from its first
/// non-zero column on (the factor keeps each row's leading zeros), and, per column, the
/// rows below the diagonal that reach it. A solve on it skips only exact zeros and
/// multiplies by reciprocal diagonals, at the cost of the envelope instead of `n²`.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Envelope {
    /// First non-zero column of each row (the row itself when none before the diagonal).
    pub first: Vec<usize>,
    /// Start of each column's rows in `col_rows` (n + 1 entries).
    col_start: Vec<usize>,
    /// Rows `k > i` whose envelope reaches column `i`, ascending, column after column.
    col_rows: Vec<usize>,
    /// Reciprocal of each diagonal entry (a product is much cheaper than a division in
    /// the solve's dependency chain).
    inv_diag: Vec<f64>,
}

impl Envelope {
    /// Buffers for an `n × n` factor (no allocation in [`Envelope::factor`] after this).
    pub fn new(n: usize) -> Self {
        Envelope {
            first: Vec::with_capacity(n),
            col_start: Vec::with_capacity(n + 1),
            col_rows: Vec::with_capacity(n * n.saturating_sub(1) / 2),
            inv_diag: Vec::with_capacity(n),
        }
    }

    /// Sets the envelope to the pattern of the leading `n × n` block of `a` (row stride
    /// `stride`): the matrix to factor, or its factor (the same pattern).
    pub fn set_pattern_of(&mut self, a: &[f64], n: usize, stride: usize) {
        self.set_pattern((0..n).map(|i| first_nonzero(a, i, stride)));
    }

    /// Sets the envelope from each row's first column that may be non-zero (a
    /// structural pattern, valid for every value the matrix takes).
    pub fn set_pattern(&mut self, first: impl Iterator<Item = usize>) {
        self.first.clear();
        self.first.extend(first);
        let n = self.first.len();
        self.col_start.clear();
        self.col_rows.clear();
        for i in 0..n {
            self.col_start.push(self.col_rows.len());
            self.col_rows
                .extend((i + 1..n).filter(|&k| self.first[k] <= i));
        }
        self.col_start.push(self.col_rows.len());
    }

    /// Reads the reciprocal diagonal of the factor in `l`.
    fn set_diagonal(&mut self, l: &[f64], n: usize, stride: usize) {
        self.inv_diag.clear();
        self.inv_diag
            .extend((0..n).map(|i| 1.0 / l[i * stride + i]));
    }

    /// Factors the leading `n × n` block of `a` in place like [`cholesky`], on this
    /// envelope (which must hold `a`'s pattern: entries left of it are zero), and keeps
    /// the factor's reciprocal diagonal for [`Envelope::solve`].
    pub fn factor(&mut self, a: &mut [f64], n: usize, stride: usize, tol: f64) -> bool {
        if !self.fits_pattern(n) {
            return false;
        }
        if !cholesky_on(a, n, stride, tol, |_, i| self.first[i]) {
            return false;
        }
        self.set_diagonal(a, n, stride);
        true
    }

    /// The reciprocal diagonal of the last factor.
    pub fn inv_diag(&self) -> &[f64] {
        &self.inv_diag
    }

    /// Whether it holds a pattern for `n` rows.
    pub fn fits_pattern(&self, n: usize) -> bool {
        self.first.len() == n && self.col_start.len() == n + 1
    }

    /// Whether it describes an `n × n` factor.
    pub fn fits(&self, n: usize) -> bool {
        self.fits_pattern(n) && self.inv_diag.len() == n
    }

    /// Solves `L Lᵀ x = b` in place, visiting only the envelope (to rounding, the
    /// solution of [`cholesky_solve`]).
    pub fn solve(&self, l: &[f64], stride: usize, b: &mut [f64]) {
        let n = self.first.len();
        let b = &mut b[..n];
        for i in 0..n {
            let mut s = b[i];
            for k in self.first[i]..i {
                s -= l[i * stride + k] * b[k];
            }
            b[i] = s * self.inv_diag[i];
        }
        for i in (0..n).rev() {
            let mut s = b[i];
            for &k in &self.col_rows[self.col_start[i]..self.col_start[i + 1]] {
                s -= l[k * stride + i] * b[k];
            }
            b[i] = s * self.inv_diag[i];
        }
    }
}

/// In-place LU factorization with partial pivoting of the `n × n` row-major matrix `a`
/// (stride `n`); `piv` receives the row permutation. Returns false if singular (a pivot
/// below `tol` times the largest entry).
pub fn lu(a: &mut [f64], n: usize, piv: &mut [usize], tol: f64) -> bool {
    let scale = a[..n * n].iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let floor = tol * scale.max(f64::MIN_POSITIVE);
    for (i, p) in piv.iter_mut().enumerate().take(n) {
        *p = i;
    }
    for k in 0..n {
        let mut best = k;
        for i in k + 1..n {
            if a[i * n + k].abs() > a[best * n + k].abs() {
                best = i;
            }
        }
        if !(a[best * n + k].abs() > floor) {
            return false;
        }
        if best != k {
            for j in 0..n {
                a.swap(k * n + j, best * n + j);
            }
            piv.swap(k, best);
        }
        let d = a[k * n + k];
        for i in k + 1..n {
            let f = a[i * n + k] / d;
            a[i * n + k] = f;
            for j in k + 1..n {
                a[i * n + j] -= f * a[k * n + j];
            }
        }
    }
    true
}

/// Solves `A x = b` in place with the factors of [`lu`]; `tmp` has length `n`.
pub fn lu_solve(a: &[f64], n: usize, piv: &[usize], b: &mut [f64], tmp: &mut [f64]) {
    for i in 0..n {
        tmp[i] = b[piv[i]];
    }
    for i in 0..n {
        let mut s = tmp[i];
        for k in 0..i {
            s -= a[i * n + k] * tmp[k];
        }
        tmp[i] = s;
    }
    for i in (0..n).rev() {
        let mut s = tmp[i];
        for k in i + 1..n {
            s -= a[i * n + k] * tmp[k];
        }
        tmp[i] = s / a[i * n + i];
    }
    b[..n].copy_from_slice(&tmp[..n]);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_envelope_factor_and_solve_give_the_dense_ones() {
        // A mass-matrix-like pattern: a coupled block (0-2), a lone row (3), a row
        // coupled to the block's start (4) and one to the lone row (5).
        let n = 6;
        let mut a = vec![0.0; n * n];
        let mut put = |i: usize, j: usize, v: f64| {
            a[i * n + j] = v;
            a[j * n + i] = v;
        };
        for (i, d) in [5.0, 4.0, 6.0, 3.0, 7.0, 2.5].iter().enumerate() {
            put(i, i, *d);
        }
        put(1, 0, 1.2);
        put(2, 1, -0.7);
        put(2, 0, 0.3);
        put(4, 0, 0.9);
        put(5, 3, -1.1);
        let mut env = Envelope::new(n);
        env.set_pattern_of(&a, n, n);
        assert_eq!(env.first, [0, 0, 0, 3, 0, 3]);
        let mut factor = a.clone();
        assert!(cholesky(&mut a, n, n, 1e-14));
        assert!(env.factor(&mut factor, n, n, 1e-14));
        let b0 = [1.0, -2.0, 0.5, 3.0, -0.25, 4.0];
        let (mut dense, mut sparse) = (b0, b0);
        cholesky_solve(&a, n, n, &mut dense);
        env.solve(&factor, n, &mut sparse);
        for (d, e) in dense.iter().zip(&sparse) {
            assert!(
                (d - e).abs() <= 1e-15 * d.abs().max(1.0),
                "{dense:?} vs {sparse:?}"
            );
        }
    }

    #[test]
    fn cholesky_and_lu_solve_a_small_system() {
        // A = [[4, 2], [2, 3]], b = [2, 1] -> x = [0.5, 0].
        let mut a = [4.0, 2.0, 2.0, 3.0];
        assert!(cholesky(&mut a, 2, 2, 1e-14));
        let mut b = [2.0, 1.0];
        cholesky_solve(&a, 2, 2, &mut b);
        assert!((b[0] - 0.5).abs() < 1e-15 && b[1].abs() < 1e-15, "{b:?}");
        let mut a = [0.0, 1.0, 2.0, 3.0];
        let mut piv = [0; 2];
        assert!(lu(&mut a, 2, &mut piv, 1e-14));
        let mut b = [1.0, 8.0];
        let mut tmp = [0.0; 2];
        lu_solve(&a, 2, &piv, &mut b, &mut tmp);
        // 0 x + y = 1, 2x + 3y = 8 -> x = 2.5, y = 1.
        assert!(
            (b[0] - 2.5).abs() < 1e-14 && (b[1] - 1.0).abs() < 1e-14,
            "{b:?}"
        );
        let mut singular = [1.0, 2.0, 2.0, 4.0];
        assert!(!lu(&mut singular, 2, &mut piv, 1e-12));
        let mut not_pd = [1.0, 2.0, 2.0, 1.0];
        assert!(!cholesky(&mut not_pd, 2, 2, 1e-12));
    }
}

/// A sparse matrix in compressed rows whose pattern is fixed at construction (the
/// structural nonzeros) and whose values are refreshed from a dense matrix when that
/// changes: the per-evaluation products then touch only the nonzeros.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Csr {
    /// Row starts (rows + 1).
    pub start: Vec<usize>,
    /// Column of each stored value.
    pub col: Vec<usize>,
    /// Values.
    pub val: Vec<f64>,
}

impl Csr {
    /// The pattern `mask` (row-major, `rows × cols`), values from `dense` (or its
    /// transpose when `transpose`).
    pub fn from_mask(mask: &[bool], rows: usize, cols: usize) -> Self {
        let mut start = vec![0];
        let mut col = Vec::new();
        for i in 0..rows {
            for j in 0..cols {
                if mask[i * cols + j] {
                    col.push(j);
                }
            }
            start.push(col.len());
        }
        let val = vec![0.0; col.len()];
        Csr { start, col, val }
    }

    /// Copies the values at the pattern from `dense` (row-major, `cols` columns), or from
    /// its transpose (`dense` is then `cols × rows`... read as `dense[j][i]`).
    pub fn refresh(&mut self, dense: &Mat, transpose: bool) {
        for i in 0..self.start.len() - 1 {
            for k in self.start[i]..self.start[i + 1] {
                let j = self.col[k];
                self.val[k] = if transpose {
                    dense.at(j, i)
                } else {
                    dense.at(i, j)
                };
            }
        }
    }

    /// `y[i] = Σ_j A_ij x[j]` for every row.
    #[inline(always)]
    pub fn mul(&self, x: &[f64], y: &mut [f64]) {
        // One running index over the stored values: a slice per row costs more than
        // its one or two entries.
        let mut k = 0;
        for (yi, &end) in y.iter_mut().zip(&self.start[1..]) {
            let mut s = 0.0;
            while k < end {
                s += self.val[k] * x[self.col[k]];
                k += 1;
            }
            *yi = s;
        }
    }

    /// Row `i` dotted with `x`.
    #[inline(always)]
    pub fn row_dot(&self, i: usize, x: &[f64]) -> f64 {
        let (mut k, end) = (self.start[i], self.start[i + 1]);
        let mut s = 0.0;
        while k < end {
            s += self.val[k] * x[self.col[k]];
            k += 1;
        }
        s
    }
}
