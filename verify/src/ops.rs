//! The symmetry operators a spec defines, as index + sign arrays, and their dense matrices.
//!
//! Every operator is a signed permutation `mirror(x)[i] = sign[i] · x[perm[i]]`, so its matrix
//! has `M[i, perm[i]] = sign[i]`. The dense builders (faer) exist for the checks and for the
//! Python tests that compare against an independent reader; training uses the index arrays.

use faer::Mat;

use crate::error::VerifyError;
use crate::spec::{Kind, Mode, Side, Spec, MAX_JOINTS, MAX_OBS_DIM};

/// Index value standing for "out of range" (a negative index in raw input).
pub const OUT_OF_RANGE: usize = usize::MAX;

/// The operators of one task (docs/spec.md, "The operators this defines").
#[derive(Debug, Clone, PartialEq)]
pub struct Operators {
    /// M_s: `M_s(s)[i] = obs_sign[i] · s[obs_perm[i]]`; `[obs_dim]`.
    pub obs_perm: Vec<usize>,
    pub obs_sign: Vec<f64>,
    /// M_a: `M_a(a)[i] = act_sign[i] · a[act_perm[i]]` (F and P of the joint table); `[act_dim]`.
    pub act_perm: Vec<usize>,
    pub act_sign: Vec<f64>,
    /// Left half: every `L` or `L+R` joint, in joint-table order; `[h]`.
    pub left: Vec<usize>,
    /// Right half: `right[k] = act_perm[left[k]]`; `[h]`.
    pub right: Vec<usize>,
    /// M̂_a = diag(half_sign), `half_sign[k] = act_sign[left[k]]`; `[h]`.
    pub half_sign: Vec<f64>,
    /// The §2.5 one-hot: `(i, j)` with `(s[i], s[j]) = (1, 0)`, swapped by M_s.
    pub onehot: Option<(usize, usize)>,
    pub obs_dim: usize,
    pub act_dim: usize,
    /// Observation layout: block `b` occupies `block_offsets[b] .. block_offsets[b] + block_dims[b]`.
    /// Empty for operators built from raw arrays.
    pub block_offsets: Vec<usize>,
    pub block_dims: Vec<usize>,
    pub block_names: Vec<String>,
    pub block_joint_indexed: Vec<bool>,
    /// Joint (action entry) names; empty for raw arrays (entries are then named `a[i]`).
    pub joint_names: Vec<String>,
    /// Side label per joint: from the spec, or inferred from `left`/`right` for raw arrays
    /// (`left[k] == right[k]` → L+R, other left entries → L, the rest → R).
    pub joint_sides: Vec<Side>,
}

/// The five dense matrices (row-major meaning: `y = M x`).
#[derive(Debug, Clone)]
pub struct DenseOperators {
    /// `obs_dim × obs_dim`.
    pub m_s: Mat<f64>,
    /// `act_dim × act_dim`.
    pub m_a: Mat<f64>,
    /// `2h × act_dim`, rows: left half, then right half.
    pub m_split: Mat<f64>,
    /// `act_dim × 2h`.
    pub m_split_inv: Mat<f64>,
    /// `h × h` diagonal.
    pub mhat_a: Mat<f64>,
}

impl Operators {
    /// Builds the operators of a validated spec, exactly as docs/spec.md defines them.
    pub fn from_spec(spec: &Spec) -> Operators {
        let act_perm: Vec<usize> = spec.joints.iter().map(|j| j.to).collect();
        let act_sign: Vec<f64> = spec.joints.iter().map(|j| f64::from(j.flip)).collect();
        let joint_sides: Vec<Side> = spec.joints.iter().map(|j| j.side).collect();
        let left: Vec<usize> = (0..spec.joints.len())
            .filter(|&i| matches!(joint_sides[i], Side::L | Side::LR))
            .collect();
        let right = left.iter().map(|&i| act_perm[i]).collect();
        let half_sign = left.iter().map(|&i| act_sign[i]).collect();

        let mut block_offsets = Vec::with_capacity(spec.obs.len());
        let mut off = 0;
        for b in &spec.obs {
            block_offsets.push(off);
            off += b.dim;
        }
        let onehot = spec.task.side_onehot.then_some((off, off + 1));
        let obs_dim = off + if onehot.is_some() { 2 } else { 0 };
        let mut obs_perm = vec![0; obs_dim];
        let mut obs_sign = vec![1.0; obs_dim];
        for (b, block) in spec.obs.iter().enumerate() {
            let o = block_offsets[b];
            if block.joints {
                for i in 0..block.dim {
                    obs_perm[o + i] = o + act_perm[i];
                    obs_sign[o + i] = act_sign[i];
                }
                continue;
            }
            // eq. 9: in asymmetric mode extrinsic blocks keep their place and only flip.
            let permutes = !(spec.task.mode == Mode::Asymmetric && block.kind == Kind::Extrinsic);
            let t = if permutes { block.to.unwrap_or(b) } else { b };
            for i in 0..block.dim {
                obs_perm[o + i] = block_offsets[t] + i;
                obs_sign[o + i] = block.sign(i);
            }
        }
        if let Some((i, j)) = onehot {
            obs_perm[i] = j;
            obs_perm[j] = i;
        }
        Operators {
            obs_perm,
            obs_sign,
            act_perm,
            act_sign,
            left,
            right,
            half_sign,
            onehot,
            obs_dim,
            act_dim: spec.joints.len(),
            block_offsets,
            block_dims: spec.obs.iter().map(|b| b.dim).collect(),
            block_names: spec.obs.iter().map(|b| b.name.clone()).collect(),
            block_joint_indexed: spec.obs.iter().map(|b| b.joints).collect(),
            joint_names: spec.joints.iter().map(|j| j.name.clone()).collect(),
            joint_sides,
        }
    }

    /// Builds operators from raw arrays (e.g. ones Python built itself), checking only that the
    /// lengths and the structural indices (`left`, `onehot`) fit and that the sizes are within a
    /// spec's bounds ([`MAX_OBS_DIM`] entries, [`MAX_JOINTS`] joints: the checks build dense
    /// `obs_dim × obs_dim` matrices); permutation entries that are negative or out of range are
    /// kept (as out of range) for the checks to report.
    pub fn from_arrays(
        obs_perm: &[i64],
        obs_sign: &[f64],
        act_perm: &[i64],
        act_sign: &[f64],
        left: &[i64],
        onehot: Option<(i64, i64)>,
    ) -> Result<Operators, VerifyError> {
        let input = |m: String| Err(VerifyError::Input(m));
        if obs_sign.len() != obs_perm.len() {
            return input(format!(
                "obs_sign has length {} but obs_perm has length {}",
                obs_sign.len(),
                obs_perm.len()
            ));
        }
        if act_sign.len() != act_perm.len() {
            return input(format!(
                "act_sign has length {} but act_perm has length {}",
                act_sign.len(),
                act_perm.len()
            ));
        }
        if act_perm.is_empty() {
            return input("act_perm is empty".into());
        }
        if obs_perm.is_empty() {
            return input("obs_perm is empty".into());
        }
        if obs_perm.len() > MAX_OBS_DIM {
            return input(format!(
                "obs_perm has {} entries, more than the {MAX_OBS_DIM} an observation may have",
                obs_perm.len()
            ));
        }
        if act_perm.len() > MAX_JOINTS {
            return input(format!(
                "act_perm has {} entries, more than the {MAX_JOINTS} joints a spec may list",
                act_perm.len()
            ));
        }
        let (obs_dim, act_dim) = (obs_perm.len(), act_perm.len());
        let idx = |v: i64| if v < 0 { OUT_OF_RANGE } else { v as usize };
        let obs_perm: Vec<usize> = obs_perm.iter().map(|&v| idx(v)).collect();
        let act_perm: Vec<usize> = act_perm.iter().map(|&v| idx(v)).collect();
        let mut left_u = Vec::with_capacity(left.len());
        for (k, &v) in left.iter().enumerate() {
            if v < 0 || v as usize >= act_dim {
                return input(format!(
                    "left[{k}] = {v} is out of range for act_dim {act_dim}"
                ));
            }
            left_u.push(v as usize);
        }
        let onehot = match onehot {
            None => None,
            Some((i, j)) => {
                for (name, v) in [("onehot[0]", i), ("onehot[1]", j)] {
                    if v < 0 || v as usize >= obs_dim {
                        return input(format!(
                            "{name} = {v} is out of range for obs_dim {obs_dim}"
                        ));
                    }
                }
                if i == j {
                    return input(format!("onehot = ({i}, {j}) names the same entry twice"));
                }
                Some((i as usize, j as usize))
            }
        };
        let right: Vec<usize> = left_u.iter().map(|&i| act_perm[i]).collect();
        let half_sign = left_u.iter().map(|&i| act_sign[i]).collect();
        let mut joint_sides = vec![Side::R; act_dim];
        for (k, &l) in left_u.iter().enumerate().rev() {
            joint_sides[l] = if right[k] == l { Side::LR } else { Side::L };
        }
        Ok(Operators {
            obs_perm,
            obs_sign: obs_sign.to_vec(),
            act_perm,
            act_sign: act_sign.to_vec(),
            left: left_u,
            right,
            half_sign,
            onehot,
            obs_dim,
            act_dim,
            block_offsets: Vec::new(),
            block_dims: Vec::new(),
            block_names: Vec::new(),
            block_joint_indexed: Vec::new(),
            joint_names: Vec::new(),
            joint_sides,
        })
    }

    /// Size of each half, `h`.
    pub fn half_dim(&self) -> usize {
        self.left.len()
    }

    /// A readable name for observation entry `idx`: `"q[3] (left_knee)"`, `"f_L[2]"`,
    /// `"onehot[0]"`, or `"s[5]"` for raw arrays.
    pub fn obs_name(&self, idx: usize) -> String {
        if idx >= self.obs_dim {
            return format!("s[{}]", fmt_index(idx));
        }
        if let Some((i, j)) = self.onehot {
            if idx == i || idx == j {
                let k = usize::from(idx == j);
                return if self.block_names.is_empty() {
                    format!("s[{idx}] (onehot[{k}])")
                } else {
                    format!("onehot[{k}]")
                };
            }
        }
        for b in 0..self.block_names.len() {
            let (o, d) = (self.block_offsets[b], self.block_dims[b]);
            if (o..o + d).contains(&idx) {
                let i = idx - o;
                let name = &self.block_names[b];
                return match self.block_joint_indexed[b] {
                    true if i < self.joint_names.len() => {
                        format!("{name}[{i}] ({})", self.joint_names[i])
                    }
                    _ => format!("{name}[{i}]"),
                };
            }
        }
        format!("s[{idx}]")
    }

    /// A readable name for action entry (joint) `j`: its MJCF name, or `"a[j]"` for raw arrays.
    pub fn joint_name(&self, j: usize) -> String {
        match self.joint_names.get(j) {
            Some(n) => n.clone(),
            None => format!("a[{}]", fmt_index(j)),
        }
    }

    /// M_s as an `obs_dim × obs_dim` matrix.
    pub fn m_s(&self) -> Mat<f64> {
        signed_perm(&self.obs_perm, &self.obs_sign)
    }

    /// M_a as an `act_dim × act_dim` matrix.
    pub fn m_a(&self) -> Mat<f64> {
        signed_perm(&self.act_perm, &self.act_sign)
    }

    /// M_split, `2h × act_dim`: `(a[left], a[right])`.
    pub fn m_split(&self) -> Mat<f64> {
        let h = self.half_dim();
        let mut m = Mat::<f64>::zeros(2 * h, self.act_dim);
        for k in 0..h {
            m[(k, self.left[k])] = 1.0;
            if self.right[k] < self.act_dim {
                m[(h + k, self.right[k])] = 1.0;
            }
        }
        m
    }

    /// M_split⁻¹, `act_dim × 2h`: each joint takes the mean of its copies in the two halves; an
    /// `L` or `R` joint has one copy (its half's value), an `L+R` joint two virtual copies
    /// (`a[j] = (a_l[k] + a_r[k]) / 2`), so `M_split⁻¹ · M_split = I` for a valid split.
    pub fn m_split_inv(&self) -> Mat<f64> {
        let h = self.half_dim();
        let n = self.act_dim;
        let mut copies: Vec<Vec<usize>> = vec![Vec::new(); n];
        for k in 0..h {
            copies[self.left[k]].push(k);
            if self.right[k] < n {
                copies[self.right[k]].push(h + k);
            }
        }
        let mut m = Mat::<f64>::zeros(n, 2 * h);
        for (j, cols) in copies.iter().enumerate() {
            let w = 1.0 / cols.len() as f64;
            for &c in cols {
                m[(j, c)] += w;
            }
        }
        m
    }

    /// M̂_a = diag(F[left]), `h × h`.
    pub fn mhat_a(&self) -> Mat<f64> {
        let h = self.half_dim();
        Mat::from_fn(h, h, |i, j| if i == j { self.half_sign[i] } else { 0.0 })
    }

    /// All five dense matrices.
    pub fn dense(&self) -> DenseOperators {
        DenseOperators {
            m_s: self.m_s(),
            m_a: self.m_a(),
            m_split: self.m_split(),
            m_split_inv: self.m_split_inv(),
            mhat_a: self.mhat_a(),
        }
    }

    /// Applies M_s to a vector (`x[perm] * sign`); out-of-range entries read as 0.
    pub fn mirror_obs(&self, s: &[f64]) -> Vec<f64> {
        gather(&self.obs_perm, &self.obs_sign, s)
    }

    /// Applies M_a to a vector.
    pub fn mirror_act(&self, a: &[f64]) -> Vec<f64> {
        gather(&self.act_perm, &self.act_sign, a)
    }
}

fn gather(perm: &[usize], sign: &[f64], x: &[f64]) -> Vec<f64> {
    perm.iter()
        .zip(sign)
        .map(|(&p, &s)| x.get(p).map_or(0.0, |v| s * v))
        .collect()
}

fn signed_perm(perm: &[usize], sign: &[f64]) -> Mat<f64> {
    let n = perm.len();
    let mut m = Mat::<f64>::zeros(n, n);
    for (i, (&p, &s)) in perm.iter().zip(sign).enumerate() {
        if p < n {
            m[(i, p)] = s;
        }
    }
    m
}

pub(crate) fn fmt_index(i: usize) -> String {
    if i == OUT_OF_RANGE {
        "<negative>".into()
    } else {
        i.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn m_split_leaves_the_row_of_a_partner_out_of_range_empty() {
        let ops = Operators::from_arrays(&[0], &[1.0], &[2, 0], &[1.0; 2], &[0], None).unwrap();
        let want = Mat::<f64>::from_fn(2, 2, |i, j| if (i, j) == (0, 0) { 1.0 } else { 0.0 });
        assert_eq!(ops.m_split(), want);
    }

    /// A partner exactly one past the end gives its joint no copy in the right half: M_split⁻¹
    /// reads a[0] from the left half only, and a[1] (in neither half) from nothing.
    #[test]
    fn m_split_inv_skips_a_partner_at_index_n() {
        let ops = Operators::from_arrays(&[0], &[1.0], &[2, 0], &[1.0; 2], &[0], None).unwrap();
        let want = Mat::<f64>::from_fn(2, 2, |i, j| if (i, j) == (0, 0) { 1.0 } else { 0.0 });
        assert_eq!(ops.m_split_inv(), want);
    }

    /// A joint-indexed block longer than the joint table names its entries by joint while there is
    /// one, then by index alone.
    #[test]
    fn obs_name_of_a_joint_indexed_block_past_the_joint_table() {
        let mut ops =
            Operators::from_arrays(&[0, 1, 2], &[1.0; 3], &[0, 1], &[1.0; 2], &[0, 1], None)
                .unwrap();
        ops.block_offsets = vec![0];
        ops.block_dims = vec![3];
        ops.block_names = vec!["q".into()];
        ops.block_joint_indexed = vec![true];
        ops.joint_names = vec!["hip".into(), "knee".into()];
        let names: Vec<String> = (0..4).map(|i| ops.obs_name(i)).collect();
        assert_eq!(names, ["q[0] (hip)", "q[1] (knee)", "q[2]", "s[3]"]);
    }

    /// MAX_OBS_DIM observation entries and MAX_JOINTS joints are taken, one more of either refused
    /// with the bound named.
    #[test]
    fn from_arrays_takes_its_bounds_and_refuses_one_more() {
        let ident = |n: usize| (0..n as i64).collect::<Vec<_>>();
        let obs =
            |n: usize| Operators::from_arrays(&ident(n), &vec![1.0; n], &[0], &[1.0], &[0], None);
        let act = |n: usize| {
            Operators::from_arrays(&[0], &[1.0], &ident(n), &vec![1.0; n], &ident(n), None)
        };
        assert!(obs(MAX_OBS_DIM).is_ok());
        let e = obs(MAX_OBS_DIM + 1).unwrap_err().to_string();
        assert!(
            e.contains("more than the 4096 an observation may have"),
            "{e}"
        );
        assert!(act(MAX_JOINTS).is_ok());
        let e = act(MAX_JOINTS + 1).unwrap_err().to_string();
        assert!(e.contains("more than the 1024 joints"), "{e}");
    }
}
