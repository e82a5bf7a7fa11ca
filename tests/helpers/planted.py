"""Errors planted in toy-reach's spec text, shared by the rollout-audit tests."""

import re


def flip_elbows(s: str) -> str:
    """Both elbows' mirror sign flipped (-1 -> 1): consistent, and physically wrong."""
    s = s.replace('name = "left_elbow"\nside = "L"\nflip = -1', 'name = "left_elbow"\nside = "L"\nflip = 1')
    return s.replace('name = "right_elbow"\nside = "R"\nflip = -1', 'name = "right_elbow"\nside = "R"\nflip = 1')


def swap_targets_and_tips(s: str) -> str:
    """target_l <-> tip_r, target_r <-> tip_l: algebraically valid (the static audit passes),
    physically wrong (the rollout audit fails)."""
    m = {"target_l": "tip_r", "target_r": "tip_l", "tip_l": "target_r", "tip_r": "target_l"}
    out = []
    for p in re.split(r"(?=^\[\[obs\]\])", s, flags=re.M):
        name = re.search(r'^name = "(\w+)"', p, flags=re.M)
        if p.startswith("[[obs]]") and name and name.group(1) in m:
            p = re.sub(r'^to = "\w+"', f'to = "{m[name.group(1)]}"', p, flags=re.M)
        out.append(p)
    return "".join(out)


# --- random errors planted in a robot task's spec (issue #47) -----------------------------------

ERROR_CLASSES = ("sign", "swap", "flip")
"""sign: a joint's F sign (both rows of a pair, or an L+R joint); swap: two joint pairs of equal
F exchange partners (a<->a', b<->b' becomes a<->b', b<->a'); flip: one component of a plain
(not joint-indexed) block changes sign (in both blocks of a `to` pair)."""


def plant(spec, kind: str, k: int, seed: int) -> list[dict]:
    """k distinct random errors of class `kind` in `spec`, as `symrl.audit.rollout.fixed_toml`
    changes (each keeps the spec valid: the static audit passes). Fewer than k where the spec has
    fewer candidates."""
    import numpy as np

    rng = np.random.default_rng(seed)
    joints = spec.joints
    pairs = sorted({tuple(sorted((i, j.to))) for i, j in enumerate(joints)})
    out = []
    if kind == "sign":
        for p in rng.permutation(len(pairs))[:k]:
            out += [dict(kind="joint", name=joints[i].name, field="flip", old=joints[i].flip, new=-joints[i].flip)
                    for i in set(pairs[p])]
    elif kind == "swap":
        lr = [p for p in pairs if p[0] != p[1]]
        free = list(rng.permutation(len(lr)))
        while len(out) < 4 * k and free:
            a = lr[free.pop(0)]
            b = next((q for q in free if joints[lr[q][0]].flip == joints[a[0]].flip), None)
            if b is None:
                continue
            free.remove(b)
            b = lr[b]
            for x, y in ((a[0], b[1]), (b[1], a[0]), (b[0], a[1]), (a[1], b[0])):
                out.append(dict(kind="joint", name=joints[x].name, field="to", old=joints[joints[x].to].name,
                                new=joints[y].name))
    elif kind == "flip":
        blocks = [i for i, b in enumerate(spec.obs) if not b.joints and b.flip_period is None and b.to >= i]
        cand = [(i, c) for i in blocks for c in range(spec.obs[i].dim)]
        for p in rng.permutation(len(cand))[:k]:
            i, c = cand[p]
            for bi in {i, spec.obs[i].to}:
                b = spec.obs[bi]
                new = sorted(set(b.flip) ^ {c})
                out.append(dict(kind="obs", name=b.name, field="flip", old=list(b.flip), new=new))
    else:
        raise ValueError(f"unknown error class {kind!r}; valid: {', '.join(ERROR_CLASSES)}")
    return out


def same_tables(a, b) -> bool:
    """Whether two specs have the same joint table and block `to`/`flip` rows."""
    return a.joints == b.joints and [(o.to, o.flip) for o in a.obs] == [(o.to, o.flip) for o in b.obs]


def one_fix(task: str, kind: str, k: int, seed: int, samples: int, folder, audit_seed: int = 0,
            check_fixed: bool = True):
    """Plant k errors of class `kind` (seed `seed`) in `task`'s shipped spec, audit it, write the
    proposed fix (``<folder>/<task>-<kind><k>-s<seed>.fixed.toml``) and audit that unless not
    `check_fixed`. Returns (planted changes, audit of the planted spec, audit of the fixed spec or
    None, whether the fixed spec's tables equal the shipped ones)."""
    from pathlib import Path

    from symrl.audit.rollout import fixed_toml, rollout_audit
    from symrl.symmetry import load_spec, standalone_text

    good = load_spec(task, warn=False)
    changes = plant(good, kind, k, seed)
    folder = Path(folder)
    path = folder / f"{task}-{kind}{k}-s{seed}.toml"
    path.write_text(fixed_toml(standalone_text(good.path), changes))
    broken = rollout_audit(str(path), samples, seed=audit_seed)
    if broken.fixed_toml is None:
        return changes, broken, None, False
    fixed_path = path.with_name(path.stem + ".fixed.toml")
    fixed_path.write_text(broken.fixed_toml)
    fixed = rollout_audit(str(fixed_path), samples, seed=audit_seed) if check_fixed else None
    return changes, broken, fixed, same_tables(load_spec(str(fixed_path), warn=False), good)


if __name__ == "__main__":  # the before/after count of issue #47
    import argparse
    import tempfile

    ap = argparse.ArgumentParser(description="How many planted-error cases one `--fix` repairs.")
    ap.add_argument("tasks", nargs="+")
    ap.add_argument("--samples", type=int, default=64)
    ap.add_argument("--seeds", type=int, default=3, help="plant seeds 0..N-1 per (class, k)")
    ap.add_argument("--classes", default=",".join(ERROR_CLASSES))
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for task in a.tasks:
            for kind in a.classes.split(","):
                ok = n = 0
                for k in (1, 2, 3):
                    for seed in range(a.seeds):
                        changes, broken, fixed, same = one_fix(task, kind, k, seed, a.samples, tmp)
                        good = same and fixed is not None and fixed.passed
                        ok, n = ok + good, n + 1
                        print(f"{task} {kind} k={k} seed={seed}: planted "
                              f"{sorted({(c['name'], c['field'], str(c['new'])) for c in changes})}; audit "
                              f"{'PASS' if broken.passed else 'FAIL'}; fixed spec "
                              f"{'none' if fixed is None else 'PASS' if fixed.passed else 'FAIL'}, "
                              f"{'equals' if same else 'differs from'} shipped", flush=True)
                        if not good:
                            print("   notes:", broken.notes, flush=True)
                print(f"== {task} {kind}: {ok}/{n} repaired by one --fix", flush=True)
