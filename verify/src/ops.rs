//! The symmetry operators a spec defines, as index + sign arrays, and their dense matrices.
//!
//! Every operator is a signed permutation `mirror(x)[i] = sign[i] · x[perm[i]]`, so its matrix
//! has `M[i, perm[i]] = sign[i]`. The dense builders (faer) exist for the checks and for the
//! Python tests that compare against an independent reader; training uses the index arrays.
//!
//! A spec with further generators (`[[generators]]`) defines one such set of operators per
//! generator ([`Group::generators`]); the group's elements are their products ([`Group::element`],
//! docs/methods.md "Groups of several generators").

use faer::Mat;

use crate::error::VerifyError;
use crate::spec::{Kind, Mode, Side, Spec, MAX_JOINTS, MAX_OBS_DIM};

/// The names of the generators, the joint table's first, e.g. `["left-right", "front-hind"]`.
fn generator_names(spec: &Spec) -> Vec<String> {
    std::iter::once(spec.task.generator.clone())
        .chain(spec.generators.iter().map(|g| g.name.clone()))
        .collect()
}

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
    /// The §2.5 one-hot: `(i, j)` with `(s[i], s[j]) = (1, 0)`, swapped by M_s (`i` its entry 0,
    /// `j` the entry this operator maps it to).
    pub onehot: Option<(usize, usize)>,
    /// Every entry of the one-hot, `onehot[b]` at `onehot_entries[b]`: |G| of them for a spec
    /// (2 with one generator), `[i, j]` for raw arrays; empty without a one-hot.
    pub onehot_entries: Vec<usize>,
    /// This operator's generator `g_i` maps one-hot entry `b` to entry `b xor onehot_bit`
    /// (`onehot_bit = 2^i`; 1 for the joint table's mirror and for raw arrays).
    pub onehot_bit: usize,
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
    /// Builds the operators of a validated spec, exactly as docs/spec.md defines them: those of
    /// the joint table's mirror (generator 0), with the one-hot of |G| entries of a spec with
    /// further generators.
    pub fn from_spec(spec: &Spec) -> Operators {
        Operators::of_generator(spec, 0)
    }

    /// The operators of generator `g` of a validated spec: 0 the joint table's mirror,
    /// `g ≥ 1` the row `spec.generators[g - 1]`.
    ///
    /// # Panics
    /// If `g > spec.generators.len()`.
    pub fn of_generator(spec: &Spec, g: usize) -> Operators {
        assert!(
            g <= spec.generators.len(),
            "generator {g} of a spec with {} generators",
            1 + spec.generators.len()
        );
        let rows = match g {
            0 => &spec.joints,
            _ => &spec.generators[g - 1].joints,
        };
        let act_perm: Vec<usize> = rows.iter().map(|j| j.to).collect();
        let act_sign: Vec<f64> = rows.iter().map(|j| f64::from(j.flip)).collect();
        let joint_sides: Vec<Side> = rows.iter().map(|j| j.side).collect();
        let left: Vec<usize> = (0..rows.len())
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
        let order = 1usize << (1 + spec.generators.len());
        let bit = 1usize << g;
        let onehot_entries: Vec<usize> = match spec.task.side_onehot {
            true => (off..off + order).collect(),
            false => Vec::new(),
        };
        let onehot = spec.task.side_onehot.then_some((off, off + bit));
        let obs_dim = off + onehot_entries.len();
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
            let (to, flip) = match g {
                0 => (block.to, &block.flip),
                _ => {
                    let row = spec.generators[g - 1].obs[b].as_ref().expect(
                        "a validated generator lists every block that is not joint-indexed",
                    );
                    (row.to, &row.flip)
                }
            };
            // eq. 9: in asymmetric mode extrinsic blocks keep their place and only flip.
            let permutes = !(spec.task.mode == Mode::Asymmetric && block.kind == Kind::Extrinsic);
            let t = if permutes { to.unwrap_or(b) } else { b };
            for i in 0..block.dim {
                obs_perm[o + i] = block_offsets[t] + i;
                obs_sign[o + i] = block.sign_with(flip, i);
            }
        }
        // generator g maps one-hot entry b to entry b xor 2^g (sign +1)
        for (b, &e) in onehot_entries.iter().enumerate() {
            obs_perm[e] = onehot_entries[b ^ bit];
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
            onehot_entries,
            onehot_bit: bit,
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
        let pair = onehot.map(|(i, j)| [i, j]);
        let entries: &[i64] = pair.as_ref().map_or(&[], |p| p.as_slice());
        Operators::from_arrays_with_onehot(obs_perm, obs_sign, act_perm, act_sign, left, entries, 1)
    }

    /// [`Operators::from_arrays`] with a one-hot of any |G| entries: `onehot[b]` is the index of
    /// entry `b` (none when empty; 2 or another power of two of them), and the operator's generator
    /// maps entry `b` to entry `b xor onehot_bit` (1 for the joint table's mirror, 2^i for generator
    /// `i`).
    pub fn from_arrays_with_onehot(
        obs_perm: &[i64],
        obs_sign: &[f64],
        act_perm: &[i64],
        act_sign: &[f64],
        left: &[i64],
        onehot: &[i64],
        onehot_bit: usize,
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
        let g = onehot.len();
        if g == 1 || (g > 2 && !g.is_power_of_two()) {
            return input(format!(
                "onehot has {g} entries; a one-hot has 2, or |G| = 2^k for k generators"
            ));
        }
        if g > 0 && !(onehot_bit.is_power_of_two() && onehot_bit < g) {
            return input(format!(
                "onehot_bit = {onehot_bit} is not a power of two below the one-hot's {g} entries"
            ));
        }
        for (b, &v) in onehot.iter().enumerate() {
            if v < 0 || v as usize >= obs_dim {
                return input(format!(
                    "onehot[{b}] = {v} is out of range for obs_dim {obs_dim}"
                ));
            }
        }
        let mut first_at: Vec<Option<usize>> = vec![None; if g > 0 { obs_dim } else { 0 }];
        for (b, &v) in onehot.iter().enumerate() {
            if let Some(c) = first_at[v as usize].replace(b) {
                return input(match g {
                    2 => format!(
                        "onehot = ({}, {}) names the same entry twice",
                        onehot[0], onehot[1]
                    ),
                    _ => format!("onehot[{b}] = {v} names the same entry as onehot[{c}]"),
                });
            }
        }
        let onehot_entries: Vec<usize> = onehot.iter().map(|&v| v as usize).collect();
        let onehot = (g > 0).then(|| (onehot_entries[0], onehot_entries[onehot_bit]));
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
            onehot_entries,
            onehot_bit,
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
        if let Some(k) = self.onehot_entries.iter().position(|&e| e == idx) {
            return if self.block_names.is_empty() {
                format!("s[{idx}] (onehot[{k}])")
            } else {
                format!("onehot[{k}]")
            };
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

/// One element of the group as signed permutations: `M_s(g_b)(s)[i] = obs_sign[i] · s[obs_perm[i]]`,
/// `M_a(g_b)(a)[j] = act_sign[j] · a[act_perm[j]]` (`act_perm` is P_b, `act_sign` F_b).
#[derive(Debug, Clone, PartialEq)]
pub struct Element {
    pub obs_perm: Vec<usize>,
    pub obs_sign: Vec<f64>,
    pub act_perm: Vec<usize>,
    pub act_sign: Vec<f64>,
}

impl Element {
    /// The identity on `obs_dim` observation and `act_dim` action entries.
    pub fn identity(obs_dim: usize, act_dim: usize) -> Element {
        Element {
            obs_perm: (0..obs_dim).collect(),
            obs_sign: vec![1.0; obs_dim],
            act_perm: (0..act_dim).collect(),
            act_sign: vec![1.0; act_dim],
        }
    }

    /// The product `self · M(g)` (apply `M(g)` first): `perm[i] = perm_g[perm_self[i]]`,
    /// `sign[i] = sign_self[i] · sign_g[perm_self[i]]`; an index out of range stays out of range.
    pub fn then(&self, g: &Operators) -> Element {
        let (obs_perm, obs_sign) =
            compose(&self.obs_perm, &self.obs_sign, &g.obs_perm, &g.obs_sign);
        let (act_perm, act_sign) =
            compose(&self.act_perm, &self.act_sign, &g.act_perm, &g.act_sign);
        Element {
            obs_perm,
            obs_sign,
            act_perm,
            act_sign,
        }
    }

    /// M_s(g_b) as an `obs_dim × obs_dim` matrix.
    pub fn m_s(&self) -> Mat<f64> {
        signed_perm(&self.obs_perm, &self.obs_sign)
    }

    /// M_a(g_b) as an `act_dim × act_dim` matrix.
    pub fn m_a(&self) -> Mat<f64> {
        signed_perm(&self.act_perm, &self.act_sign)
    }
}

/// `(A·B)(x) = A(B(x))` of two signed permutations in index form.
fn compose(
    perm_a: &[usize],
    sign_a: &[f64],
    perm_b: &[usize],
    sign_b: &[f64],
) -> (Vec<usize>, Vec<f64>) {
    perm_a
        .iter()
        .zip(sign_a)
        .map(|(&p, &s)| match (perm_b.get(p), sign_b.get(p)) {
            (Some(&q), Some(&t)) => (q, s * t),
            _ => (OUT_OF_RANGE, s),
        })
        .unzip()
}

/// Where the base policy's outputs go under each element: `idx[b][k] = P_b[D[k]]`,
/// `sign[b][k] = F_b[D[k]]` (docs/methods.md, "The base policy's joints").
#[derive(Debug, Clone, PartialEq)]
pub struct Parts {
    /// `[|G|][h]`: the joint element `b` places base output `k` on.
    pub idx: Vec<Vec<usize>>,
    /// `[|G|][h]`: its sign.
    pub sign: Vec<Vec<f64>>,
}

/// The group G of a spec's generators (docs/methods.md, "Groups of several generators"): element
/// `b` in `0..2^k` is `M(g_{i1}) · M(g_{i2}) · …` over the set bits `i1 < i2 < …` of `b`.
#[derive(Debug, Clone, PartialEq)]
pub struct Group {
    /// Generator names, the joint table's (`task.generator`) first.
    pub names: Vec<String>,
    /// Each generator's operators (its own sides and halves); `generators[0]` is
    /// [`Operators::from_spec`].
    pub generators: Vec<Operators>,
    /// `task.group_order`, if the spec declares it.
    pub declared_order: Option<usize>,
}

impl Group {
    /// The group of a validated spec (of one generator: {e, g}).
    pub fn from_spec(spec: &Spec) -> Group {
        Group {
            names: generator_names(spec),
            generators: (0..=spec.generators.len())
                .map(|g| Operators::of_generator(spec, g))
                .collect(),
            declared_order: spec.task.group_order,
        }
    }

    /// |G| = 2^k, k the number of generators.
    pub fn order(&self) -> usize {
        1 << self.generators.len()
    }

    /// The generators whose product element `b` is, in product order.
    pub fn factors(&self, b: usize) -> Vec<usize> {
        (0..self.generators.len())
            .filter(|i| b >> i & 1 == 1)
            .collect()
    }

    /// Element `b`: the identity for `b = 0`, else the product of its [`Group::factors`].
    pub fn element(&self, b: usize) -> Element {
        let g0 = &self.generators[0];
        self.factors(b)
            .into_iter()
            .fold(Element::identity(g0.obs_dim, g0.act_dim), |e, i| {
                e.then(&self.generators[i])
            })
    }

    /// Every element, `b = 0 .. |G| - 1`.
    pub fn elements(&self) -> Vec<Element> {
        (0..self.order()).map(|b| self.element(b)).collect()
    }

    /// A readable name for element `b`: `e`, `left-right`, `left-right·front-hind`.
    pub fn element_name(&self, b: usize) -> String {
        match b {
            0 => "e".to_owned(),
            _ => self
                .factors(b)
                .into_iter()
                .map(|i| self.names[i].as_str())
                .collect::<Vec<_>>()
                .join("·"),
        }
    }

    /// D: the joints that are `L` or `L+R` under every generator, in joint-table order (for one
    /// generator, its `left`).
    pub fn base_joints(&self) -> Vec<usize> {
        (0..self.generators[0].act_dim)
            .filter(|&j| {
                self.generators
                    .iter()
                    .all(|g| matches!(g.joint_sides.get(j), Some(Side::L | Side::LR)))
            })
            .collect()
    }

    /// Each element's placement of the base joints ([`Parts`]); for one generator
    /// `[left, right]` with signs `[1, half_sign]`.
    pub fn parts(&self) -> Parts {
        let base = self.base_joints();
        let mut idx = Vec::with_capacity(self.order());
        let mut sign = Vec::with_capacity(self.order());
        for e in self.elements() {
            idx.push(base.iter().map(|&d| e.act_perm[d]).collect());
            sign.push(base.iter().map(|&d| e.act_sign[d]).collect());
        }
        Parts { idx, sign }
    }

    /// The merge weight of each joint: 1 / the number of (element, base joint) pairs that place
    /// it (1 for a joint no part places).
    pub fn merge_weight(&self) -> Vec<f64> {
        let n = self.generators[0].act_dim;
        let mut copies = vec![0usize; n];
        for row in self.parts().idx {
            for j in row {
                if j < n {
                    copies[j] += 1;
                }
            }
        }
        copies.iter().map(|&c| 1.0 / c.max(1) as f64).collect()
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
