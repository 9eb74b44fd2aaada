//! The interior point's normal matrix `H + G' D G` (cyclically banded in the coefficients, dense
//! in the scalars) and the passes over the linear rows that build it and multiply by `G`, `G'`.

use nalgebra::DMatrix;

use super::super::{cyclic, LinearRows, Program};

/// The normal matrix `H + G' D G`: cyclically banded (half-width `p`) in the first `k`
/// variables, dense in the others. One flat array: the band (`N(i, (i + d) mod k)` at `i (p +
/// 1) + d`, `d <= p`), then the border (`N(i, k + b)` at `cb0 + i nb + b`), then the corner
/// (`N(k + a, k + b)`, `a <= b`, at `bb0 + a nb + b`).
pub(super) struct Normal {
    pub(super) k: usize,
    pub(super) n: usize,
    pub(super) p: usize,
    pub(super) data: Vec<f64>,
    pub(super) cb0: usize,
    pub(super) bb0: usize,
}

impl Normal {
    pub(super) fn new(k: usize, n: usize, p: usize) -> Self {
        let nb = n - k;
        let cb0 = k * (p + 1);
        let bb0 = cb0 + k * nb;
        Normal {
            k,
            n,
            p,
            data: vec![0.0; bb0 + nb * nb],
            cb0,
            bb0,
        }
    }

    pub(super) fn clear(&mut self) {
        self.data.fill(0.0);
    }

    pub(super) fn band(&self, i: usize, d: usize) -> f64 {
        self.data[i * (self.p + 1) + d]
    }

    pub(super) fn cb(&self, i: usize, b: usize) -> f64 {
        self.data[self.cb0 + i * (self.n - self.k) + b]
    }

    pub(super) fn bb(&self, a: usize, b: usize) -> f64 {
        self.data[self.bb0 + a * (self.n - self.k) + b]
    }

    /// Adds `v` to `N(i, j)` and `N(j, i)` (once if `i == j`).
    #[inline]
    pub(super) fn add(&mut self, i: usize, j: usize, v: f64) {
        let at = self.position(i, j);
        self.data[at] += v;
    }

    /// Where `N(i, j)` (and `N(j, i)`) is kept in `data`.
    pub(super) fn position(&self, i: usize, j: usize) -> usize {
        let (k, p, nb) = (self.k, self.p, self.n - self.k);
        match (i < k, j < k) {
            (true, true) => {
                let d = cyclic(j + k - i, k);
                if d <= p {
                    i * (p + 1) + d
                } else {
                    j * (p + 1) + (k - d)
                }
            }
            (true, false) => self.cb0 + i * nb + (j - k),
            (false, true) => self.cb0 + j * nb + (i - k),
            (false, false) => self.bb0 + (i.min(j) - k) * nb + (i.max(j) - k),
        }
    }

    /// `out = N v`.
    pub(super) fn mul(&self, v: &[f64], out: &mut [f64]) {
        let (k, p, nb) = (self.k, self.p, self.n - self.k);
        out.fill(0.0);
        for i in 0..k {
            for d in 0..=p {
                let a = self.band(i, d);
                let j = cyclic(i + d, k);
                out[i] += a * v[j];
                if d != 0 {
                    out[j] += a * v[i];
                }
            }
        }
        // The border by column: each scalar's sum in a register (adding into `out[k + b]` row
        // by row made one chain of dependent stores of all `k` rows).
        for b in 0..nb {
            let vb = v[k + b];
            let mut sum = 0.0;
            for i in 0..k {
                let a = self.cb(i, b);
                out[i] += a * vb;
                sum += a * v[i];
            }
            out[k + b] += sum;
        }
        for a in 0..nb {
            for b in a..nb {
                let x = self.bb(a, b);
                out[k + a] += x * v[k + b];
                if a != b {
                    out[k + b] += x * v[k + a];
                }
            }
        }
    }

    /// The whole matrix, dense (for small `k`, and for the tests).
    pub(super) fn dense(&self) -> DMatrix<f64> {
        let (k, p, nb) = (self.k, self.p, self.n - self.k);
        let mut m = DMatrix::zeros(self.n, self.n);
        let mut put = |i: usize, j: usize, v: f64| {
            m[(i, j)] += v;
            if i != j {
                m[(j, i)] += v;
            }
        };
        for i in 0..k {
            for d in 0..=p {
                put(i, cyclic(i + d, k), self.band(i, d));
            }
            for b in 0..nb {
                put(i, k + b, self.cb(i, b));
            }
        }
        for a in 0..nb {
            for b in a..nb {
                put(k + a, k + b, self.bb(a, b));
            }
        }
        m
    }
}

/// Most columns of a row that [`Runs`] groups (a rate row has nine; longer rows are taken one
/// by one).
pub(super) const RUN_COLUMNS: usize = 12;

/// Pairs of entries of a row of [`RUN_COLUMNS`] entries.
pub(super) const PAIRS: usize = RUN_COLUMNS * (RUN_COLUMNS + 1) / 2;

/// The linear rows as runs of consecutive rows on the same columns (one point's torque rows,
/// one interval's rate rows: up to `2 n` rows on the same five or nine columns), for the
/// passes over the rows: a run reads its columns' values once, keeps their sums in registers
/// across its rows (a kernel per row length, unrolled) and writes them once. Each sum still adds
/// the rows' terms in the rows' order, so every pass gives what one row after another gives, to
/// the bit.
pub(super) struct Runs {
    /// Per run: its first row, the row after its last, and where its pairs' positions in the
    /// normal matrix start in `pos`; `u32::MAX` where its rows are taken one by one (a row
    /// without entries or longer than [`RUN_COLUMNS`], or two of its pairs at one position).
    pub(super) runs: Vec<(u32, u32, u32)>,
    /// The positions in the normal matrix of every pair of entries (`a <= b`) of each run's
    /// columns, and of each row taken one by one, for [`Runs::add_rows`].
    pub(super) pos: Vec<u32>,
}

/// Calls `$f::<N>($args)` for the row length `$n` (1 to [`RUN_COLUMNS`]).
macro_rules! by_length {
    ($n:expr, $f:ident, $($args:expr),*) => {
        match $n {
            1 => $f::<1>($($args),*),
            2 => $f::<2>($($args),*),
            3 => $f::<3>($($args),*),
            4 => $f::<4>($($args),*),
            5 => $f::<5>($($args),*),
            6 => $f::<6>($($args),*),
            7 => $f::<7>($($args),*),
            8 => $f::<8>($($args),*),
            9 => $f::<9>($($args),*),
            10 => $f::<10>($($args),*),
            11 => $f::<11>($($args),*),
            _ => $f::<12>($($args),*),
        }
    };
}

/// The pairs' positions of row `c` (`a <= b`), appended to `pos`.
pub(super) fn pair_positions(c: &[u32], nm: &Normal, pos: &mut Vec<u32>) {
    for a in 0..c.len() {
        for b in a..c.len() {
            pos.push(nm.position(c[a] as usize, c[b] as usize) as u32);
        }
    }
}

impl Runs {
    pub(super) fn new(rows: &LinearRows, nm: &Normal) -> Self {
        let (mut runs, mut pos) = (Vec::new(), Vec::new());
        let mut r = 0;
        while r < rows.len() {
            let c = rows.row(r).0;
            let mut end = r + 1;
            while end < rows.len() && rows.row(end).0 == c {
                end += 1;
            }
            let at = pos.len();
            pair_positions(c, nm, &mut pos);
            let mut seen = pos[at..].to_vec();
            seen.sort_unstable();
            seen.dedup();
            if (1..=RUN_COLUMNS).contains(&c.len()) && seen.len() == pos.len() - at {
                runs.push((r as u32, end as u32, at as u32));
            } else {
                pos.truncate(at);
                for row in r..end {
                    pair_positions(rows.row(row).0, nm, &mut pos);
                }
                runs.push((r as u32, end as u32, u32::MAX));
            }
            r = end;
        }
        Runs { runs, pos }
    }

    /// `out[r] = a_r x` for every row.
    pub(super) fn mul(&self, rows: &LinearRows, x: &[f64], out: &mut [f64]) {
        for &(a, b, at) in &self.runs {
            let (a, b) = (a as usize, b as usize);
            let c = rows.row(a).0;
            if at == u32::MAX {
                for (r, o) in (a..b).zip(&mut out[a..b]) {
                    let (c, v) = rows.row(r);
                    *o = c.iter().zip(v).map(|(&j, &a)| a * x[j as usize]).sum();
                }
            } else {
                let vals = &rows.val[rows.start[a]..rows.start[b]];
                by_length!(c.len(), mul_run, c, vals, x, &mut out[a..b]);
            }
        }
    }

    /// `out += A' z`, and with `size`, `size += |A|' |z|` (the size of the terms).
    pub(super) fn add_transposed(
        &self,
        rows: &LinearRows,
        z: &[f64],
        out: &mut [f64],
        mut size: Option<&mut [f64]>,
    ) {
        for &(a, b, at) in &self.runs {
            let (a, b) = (a as usize, b as usize);
            if at == u32::MAX {
                for r in a..b {
                    let (c, v) = rows.row(r);
                    for (&j, &a) in c.iter().zip(v) {
                        let t = a * z[r];
                        out[j as usize] += t;
                        if let Some(s) = size.as_deref_mut() {
                            s[j as usize] += t.abs();
                        }
                    }
                }
                continue;
            }
            let c = rows.row(a).0;
            let vals = &rows.val[rows.start[a]..rows.start[b]];
            match size.as_deref_mut() {
                Some(s) => by_length!(c.len(), add_sized_run, c, vals, &z[a..b], out, s),
                None => by_length!(c.len(), add_run, c, vals, &z[a..b], out),
            }
        }
    }

    /// Adds `G' D G` of the linear rows into the normal matrix.
    pub(super) fn add_rows(&self, rows: &LinearRows, d: &[f64], nm: &mut Normal) {
        let (mut next, mut acc) = (0, [0.0; PAIRS]);
        for &(a, b, at) in &self.runs {
            let (a, b) = (a as usize, b as usize);
            if at == u32::MAX {
                for r in a..b {
                    let v = rows.row(r).1;
                    for x in 0..v.len() {
                        let dx = d[r] * v[x];
                        for &vy in &v[x..] {
                            nm.data[self.pos[next] as usize] += dx * vy;
                            next += 1;
                        }
                    }
                }
                continue;
            }
            let c = rows.row(a).0;
            let n = c.len();
            let pos = &self.pos[at as usize..at as usize + n * (n + 1) / 2];
            next = at as usize + pos.len();
            let vals = &rows.val[rows.start[a]..rows.start[b]];
            let io = (&mut nm.data[..], &mut acc);
            by_length!(n, rows_run, pos, vals, &d[a..b], io);
        }
    }
}

/// [`Runs::mul`] on one run of rows of `N` entries on the columns `c`.
#[inline]
pub(super) fn mul_run<const N: usize>(c: &[u32], vals: &[f64], x: &[f64], out: &mut [f64]) {
    let xs: [f64; N] = std::array::from_fn(|t| x[c[t] as usize]);
    for (o, v) in out.iter_mut().zip(vals.as_chunks::<N>().0) {
        *o = v.iter().zip(&xs).map(|(&a, &x)| a * x).sum();
    }
}

/// [`Runs::add_transposed`] on one run, without the terms' size.
#[inline]
pub(super) fn add_run<const N: usize>(c: &[u32], vals: &[f64], z: &[f64], out: &mut [f64]) {
    let mut acc: [f64; N] = std::array::from_fn(|t| out[c[t] as usize]);
    for (v, &zr) in vals.as_chunks::<N>().0.iter().zip(z) {
        for (s, &a) in acc.iter_mut().zip(v) {
            *s += a * zr;
        }
    }
    for (&j, &s) in c.iter().zip(&acc) {
        out[j as usize] = s;
    }
}

/// [`Runs::add_transposed`] on one run, with the terms' size.
#[inline]
pub(super) fn add_sized_run<const N: usize>(
    c: &[u32],
    vals: &[f64],
    z: &[f64],
    out: &mut [f64],
    size: &mut [f64],
) {
    let mut acc: [f64; N] = std::array::from_fn(|t| out[c[t] as usize]);
    let mut abs: [f64; N] = std::array::from_fn(|t| size[c[t] as usize]);
    for (v, &zr) in vals.as_chunks::<N>().0.iter().zip(z) {
        for ((s, m), &a) in acc.iter_mut().zip(abs.iter_mut()).zip(v) {
            let t = a * zr;
            *s += t;
            *m += t.abs();
        }
    }
    for ((&j, &s), &m) in c.iter().zip(&acc).zip(&abs) {
        out[j as usize] = s;
        size[j as usize] = m;
    }
}

/// [`Runs::add_rows`] on one run: `d_r a_r a_r'` of each row into the pairs' positions `pos`.
#[inline]
pub(super) fn rows_run<const N: usize>(
    pos: &[u32],
    vals: &[f64],
    d: &[f64],
    (data, acc): (&mut [f64], &mut [f64; PAIRS]),
) {
    for (s, &q) in acc.iter_mut().zip(pos) {
        *s = data[q as usize];
    }
    for (v, &dr) in vals.as_chunks::<N>().0.iter().zip(d) {
        let mut p = 0;
        for x in 0..N {
            let dx = dr * v[x];
            for &vy in &v[x..] {
                acc[p] += dx * vy;
                p += 1;
            }
        }
    }
    for (&s, &q) in acc.iter().zip(pos) {
        data[q as usize] = s;
    }
}

/// Half-width of the band of the coefficients coupled by any row or term (cyclic distance).
pub(super) fn half_width(prog: &Program) -> usize {
    let k = prog.k;
    let cyc = |a: usize, b: usize| {
        let d = (b + k - a) % k;
        d.min(k - d)
    };
    // The widest pair of coefficients (index below `k`) of a row or term.
    let span = |c: &[usize]| {
        let mut p = 0;
        for (a, &i) in c.iter().enumerate().filter(|&(_, &i)| i < k) {
            for &j in c[a + 1..].iter().filter(|&&j| j < k) {
                p = p.max(cyc(i, j));
            }
        }
        p
    };
    let mut cols = Vec::with_capacity(RUN_COLUMNS);
    let mut p = 0;
    for r in 0..prog.rows.len() {
        cols.clear();
        cols.extend(prog.rows.row(r).0.iter().map(|&j| j as usize));
        p = p.max(span(&cols));
    }
    for s in &prog.sums {
        for t in &s.terms {
            p = p.max(span(&t.idx));
        }
    }
    p.max(1)
}
