//! Property tests: random valid specs pass every check and their operators are involutions;
//! corrupting one permutation entry or one sign of a mirrored pair is always detected.

use proptest::prelude::*;

use verify::{check_arrays, spec, Operators};

/// The entries of a block that is not joint-indexed: `period * reps` of them, `flips` inside one
/// period (written as a `flip_period` when `periodic`).
#[derive(Debug, Clone)]
struct Shape {
    period: usize,
    reps: usize,
    flips: Vec<usize>,
    periodic: bool,
    extrinsic: bool,
}

impl Shape {
    fn dim(&self) -> usize {
        self.period * self.reps
    }
}

/// One observation block of a generated spec.
#[derive(Debug, Clone)]
enum Block {
    /// Follows the joint table.
    Joints,
    /// Maps to itself.
    SelfMapped(Shape),
    /// Two blocks `p<k>_l`, `p<k>_r` that swap with identical flips.
    Pair(Shape),
}

#[derive(Debug, Clone)]
struct GenSpec {
    /// (name, side, flip, to) in action order.
    joints: Vec<(String, &'static str, i8, String)>,
    blocks: Vec<Block>,
    asymmetric: bool,
    onehot: bool,
    totals: bool,
    /// Positions at which the halves of each `Pair` block are placed (shuffled layout).
    order: Vec<usize>,
    seed: u64,
}

fn flips_of(mask: &[bool]) -> Vec<usize> {
    mask.iter()
        .enumerate()
        .filter(|(_, &b)| b)
        .map(|(i, _)| i)
        .collect()
}

fn block() -> impl Strategy<Value = Block> {
    let shape = (1usize..4, 1usize..4, any::<bool>(), any::<bool>())
        .prop_flat_map(|(p, r, periodic, ext)| {
            (
                Just(p),
                Just(r),
                prop::collection::vec(any::<bool>(), p),
                Just(periodic),
                Just(ext),
            )
        })
        .prop_map(|(period, reps, m, periodic, extrinsic)| Shape {
            period,
            reps,
            flips: flips_of(&m),
            periodic,
            extrinsic,
        });
    prop_oneof![
        1 => Just(Block::Joints),
        2 => shape.clone().prop_map(Block::SelfMapped),
        3 => shape.prop_map(Block::Pair),
    ]
}

fn gen_spec() -> impl Strategy<Value = GenSpec> {
    let joints = (0usize..5, 0usize..3)
        .prop_filter("at least one joint", |(p, c)| p + c > 0)
        .prop_flat_map(|(pairs, central)| {
            (
                prop::collection::vec(any::<bool>(), pairs),
                prop::collection::vec(any::<bool>(), central),
            )
        })
        .prop_map(|(pair_flips, central_flips)| {
            let f = |b: bool| if b { -1i8 } else { 1 };
            let mut rows = Vec::new();
            for (k, &b) in pair_flips.iter().enumerate() {
                rows.push((format!("l{k}"), "L", f(b), format!("r{k}")));
                rows.push((format!("r{k}"), "R", f(b), format!("l{k}")));
            }
            for (k, &b) in central_flips.iter().enumerate() {
                rows.push((format!("c{k}"), "L+R", f(b), format!("c{k}")));
            }
            rows
        })
        .prop_shuffle();
    let blocks = prop::collection::vec(block(), 1..6);
    (
        joints,
        blocks,
        any::<bool>(),
        any::<bool>(),
        any::<bool>(),
        any::<u64>(),
    )
        .prop_flat_map(|(joints, blocks, asymmetric, onehot, totals, seed)| {
            let halves: usize = blocks
                .iter()
                .map(|b| {
                    if matches!(b, Block::Pair { .. }) {
                        2
                    } else {
                        1
                    }
                })
                .sum();
            let order = Just((0..halves).collect::<Vec<_>>()).prop_shuffle();
            (
                Just(joints),
                Just(blocks),
                Just(asymmetric),
                Just(onehot),
                Just(totals),
                order,
                Just(seed),
            )
        })
        .prop_map(
            |(joints, blocks, asymmetric, onehot, totals, order, seed)| GenSpec {
                joints,
                blocks,
                asymmetric,
                onehot,
                totals,
                order,
                seed,
            },
        )
}

fn obs_row(name: &str, b: &Shape, to: Option<&str>) -> String {
    let kind = if b.extrinsic {
        "extrinsic"
    } else {
        "intrinsic"
    };
    let flips: Vec<String> = b.flips.iter().map(|i| i.to_string()).collect();
    let mut s = format!(
        "[[obs]]\nname = \"{name}\"\ndim = {}\nkind = \"{kind}\"\nflip = [{}]\n",
        b.dim(),
        flips.join(", ")
    );
    if b.periodic {
        s.push_str(&format!("flip_period = {}\n", b.period));
    }
    if let Some(t) = to {
        s.push_str(&format!("to = \"{t}\"\n"));
    }
    s.push('\n');
    s
}

fn render(g: &GenSpec) -> String {
    let n = g.joints.len();
    let mut rows: Vec<(String, usize)> = Vec::new(); // (text, dim), before shuffling
    for (k, b) in g.blocks.iter().enumerate() {
        match b {
            Block::Joints => rows.push((
                format!(
                    "[[obs]]\nname = \"q{k}\"\ndim = {n}\nkind = \"intrinsic\"\njoints = true\n\n"
                ),
                n,
            )),
            Block::SelfMapped(b) => rows.push((obs_row(&format!("b{k}"), b, None), b.dim())),
            Block::Pair(b) => {
                let (l, r) = (format!("p{k}_l"), format!("p{k}_r"));
                rows.push((obs_row(&l, b, Some(&r)), b.dim()));
                rows.push((obs_row(&r, b, Some(&l)), b.dim()));
            }
        }
    }
    let total_obs: usize = rows.iter().map(|r| r.1).sum();
    let mode = if g.asymmetric {
        "asymmetric"
    } else {
        "symmetric"
    };
    let mut s = format!(
        "[task]\nname = \"gen\"\nmode = \"{mode}\"\nside_onehot = {}\n",
        g.onehot
    );
    if g.totals {
        s.push_str(&format!("total_obs = {total_obs}\ntotal_act = {n}\n"));
    }
    s.push('\n');
    for (name, side, flip, to) in &g.joints {
        s.push_str(&format!(
            "[[joints]]\nname = \"{name}\"\nside = \"{side}\"\nflip = {flip}\nto = \"{to}\"\n\n"
        ));
    }
    for &i in &g.order {
        s.push_str(&rows[i].0);
    }
    s.push_str("[train]\nclip = 0.2\n");
    s
}

fn operators(g: &GenSpec) -> Operators {
    let text = render(g);
    let spec = spec::parse(&text, "gen.toml").unwrap_or_else(|e| panic!("{e}\n{text}"));
    Operators::from_spec(&spec)
}

/// Deterministic values in [-1, 1) from a seed (splitmix64).
fn values(seed: u64, n: usize) -> Vec<f64> {
    let mut x = seed;
    (0..n)
        .map(|_| {
            x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = x;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        })
        .collect()
}

fn i64s(v: &[usize]) -> Vec<i64> {
    v.iter().map(|&x| x as i64).collect()
}

fn onehot(o: &Operators) -> Option<(i64, i64)> {
    o.onehot.map(|(i, j)| (i as i64, j as i64))
}

/// `sign` with the entry `at` picks among those `perm` maps to another entry flipped, and that
/// entry; None when every entry maps to itself.
fn flip_one_paired(
    perm: &[usize],
    sign: &[f64],
    at: prop::sample::Index,
) -> Option<(usize, Vec<f64>)> {
    let paired: Vec<usize> = (0..perm.len()).filter(|&i| perm[i] != i).collect();
    if paired.is_empty() {
        return None;
    }
    let i = paired[at.index(paired.len())];
    let mut sign = sign.to_vec();
    sign[i] = -sign[i];
    Some((i, sign))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn valid_specs_pass_every_check(g in gen_spec()) {
        let o = operators(&g);
        let r = verify::static_checks(&o).unwrap();
        for c in &r.checks {
            prop_assert!(c.passed, "{}: {} > {}: {}\n{}", c.name, c.residual, c.tolerance, c.detail, render(&g));
        }
        // The same operators given as raw arrays pass too.
        let raw = check_arrays(
            &i64s(&o.obs_perm), &o.obs_sign, &i64s(&o.act_perm), &o.act_sign, &i64s(&o.left), onehot(&o)
        ).unwrap();
        prop_assert!(raw.passed(), "{:#?}", raw);
    }

    #[test]
    fn mirroring_twice_is_identity(g in gen_spec()) {
        let o = operators(&g);
        let s = values(g.seed, o.obs_dim);
        prop_assert_eq!(o.mirror_obs(&o.mirror_obs(&s)), s.clone());
        let a = values(g.seed ^ 1, o.act_dim);
        prop_assert_eq!(o.mirror_act(&o.mirror_act(&a)), a.clone());
        // The gather and the dense matrix agree.
        let m = o.m_s();
        let dense: Vec<f64> = (0..o.obs_dim).map(|i| (0..o.obs_dim).map(|j| m[(i, j)] * s[j]).sum()).collect();
        prop_assert_eq!(o.mirror_obs(&s), dense);
        // eq. 3 on a vector: split, swap through M̂_a, recombine.
        let h = o.half_dim();
        let (al, ar): (Vec<f64>, Vec<f64>) =
            (o.left.iter().map(|&i| a[i]).collect(), o.right.iter().map(|&i| a[i]).collect());
        let mut split = vec![0.0; 2 * h];
        for k in 0..h {
            split[k] = ar[k] / o.half_sign[k];
            split[h + k] = o.half_sign[k] * al[k];
        }
        let inv = o.m_split_inv();
        let rebuilt: Vec<f64> = (0..o.act_dim).map(|j| (0..2 * h).map(|c| inv[(j, c)] * split[c]).sum()).collect();
        prop_assert_eq!(rebuilt, o.mirror_act(&a));
        // The one-hot (1, 0) becomes (0, 1).
        if let Some((i, j)) = o.onehot {
            let mut e = vec![0.0; o.obs_dim];
            e[i] = 1.0;
            let m = o.mirror_obs(&e);
            prop_assert!(m[j] == 1.0 && m[i] == 0.0);
        }
    }

    #[test]
    fn a_corrupted_permutation_entry_is_detected(
        g in gen_spec(), at in any::<prop::sample::Index>(), to in any::<prop::sample::Index>()
    ) {
        let o = operators(&g);
        prop_assume!(o.act_dim > 1);
        let i = at.index(o.act_dim);
        let mut perm = i64s(&o.act_perm);
        // Another index: shift by 1..n-1 so it always differs from the current one.
        let shift = 1 + to.index(o.act_dim - 1);
        perm[i] = ((o.act_perm[i] + shift) % o.act_dim) as i64;
        let r = check_arrays(&i64s(&o.obs_perm), &o.obs_sign, &perm, &o.act_sign, &i64s(&o.left), onehot(&o)).unwrap();
        let perm_ok = r.check("act_permutation").unwrap().passed;
        let inv_ok = r.check("act_involution").unwrap().passed;
        prop_assert!(!perm_ok || !inv_ok, "act_perm[{}] = {} went unnoticed", i, perm[i]);
        prop_assert!(!r.passed());
    }

    #[test]
    fn a_flipped_sign_on_one_side_of_a_pair_is_detected(g in gen_spec(), at in any::<prop::sample::Index>()) {
        let o = operators(&g);
        // Actions: a joint whose partner is another joint.
        if let Some((i, sign)) = flip_one_paired(&o.act_perm, &o.act_sign, at) {
            let r = check_arrays(
                &i64s(&o.obs_perm), &o.obs_sign, &i64s(&o.act_perm), &sign, &i64s(&o.left), onehot(&o)
            ).unwrap();
            let c = r.check("act_involution").unwrap();
            prop_assert!(!c.passed, "act_sign[{}] flipped went unnoticed", i);
            prop_assert!(c.detail.contains(&format!("a[{i}]")), "{}", c.detail);
        }
        // Observations: an entry that maps to another entry.
        if let Some((i, sign)) = flip_one_paired(&o.obs_perm, &o.obs_sign, at) {
            let r = check_arrays(
                &i64s(&o.obs_perm), &sign, &i64s(&o.act_perm), &o.act_sign, &i64s(&o.left), onehot(&o)
            ).unwrap();
            prop_assert!(!r.check("obs_involution").unwrap().passed, "obs_sign[{}] flipped went unnoticed", i);
        }
    }
}
