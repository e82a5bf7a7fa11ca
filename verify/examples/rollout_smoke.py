"""Smoke test of the rollout-audit bindings against a built wheel:
PYTHONPATH=<unzipped wheel> python verify/examples/rollout_smoke.py"""
import sys, time
import os
TOY = os.path.join(os.path.dirname(__file__), "../../tasks/toy-reach.toml")
import numpy as np
from symrl import _verify as v
print(v.__file__)
assert issubclass(v.SpecError, v.VerifyError) and issubclass(v.VerifyError, ValueError)
a = np.zeros((4, 3)); b = np.array([[0.1,0,0],[0,-0.5,0],[0,0,0.2],[0.3,0,0]])
c = v.paired_check("obs_mirror", a, b, 0.4, ["q[0] (a)", "q[1] (left_knee)", "q[2] (c)"])
print(c); print(c.to_dict())
assert not c.passed and abs(c.mean - 0.275) < 1e-12 and c.worst[0][0] == "q[1] (left_knee)"
# Fortran-ordered and int inputs are converted
c2 = v.paired_check("x", np.asfortranarray(a), np.asfortranarray(b), 0.5, rtol=0.0)
assert c2.passed and c2.worst[0] == ("[1]", 0.5), c2.worst
rng = np.random.default_rng(0)
x = rng.normal(size=(150, 4)); y = rng.normal(size=(150, 4)) + [0, 0, 1, 0]
t = v.two_sample_check("init", x, y, alpha=0.01, permutations=200, seed=0)
print(t); assert not t.passed and t.worst[0][0] == "[2]" and t.p_value < 0.01
t = v.two_sample_check("init", x, rng.normal(size=(150, 4)))
print(t.p_value, t.passed)
d = 12
sp = np.array([3, 4, 5, 0, 1, 2, 6, 7, 8, 9, 10, 11]); ss = np.array([1., -1, 1, 1, -1, 1, 1, -1, 1, 1, -1, 1])
tp = sp.copy(); ts = ss.copy(); ts[8] = -1
x = rng.normal(size=(200, d)); y = x[:, tp] * ts
t0 = time.time()
r = v.nearest_operator(x, y, sp, ss, [list(range(6)), list(range(6, 12))], lam=1e-3)
print(time.time() - t0, r)
assert (r["perm"] == tp).all() and (r["sign"] == ts).all() and r["changed"] == [(8, 8, 1.0, 8, -1.0)]
assert r["perm"].dtype == np.int64 and r["sign"].dtype == np.float64
try:
    x[0, 0] = np.nan; v.nearest_operator(x, y, sp, ss, [list(range(12))])
except v.VerifyError as e:
    print("VerifyError:", e); assert type(e) is v.VerifyError
try:
    v.nearest_operator(x[:, :3], y[:, :3], [0, 1, 2], [1., 1, 1], [[0, 1, 2]], max_iter=1)
except v.VerifyError as e:
    print("VerifyError:", e)
try:
    v.paired_check("x", a, b[:, :2], 0.1)
except v.VerifyError as e:
    print("VerifyError:", e)
# larger group timing: g = 60
g = 60; x = rng.normal(size=(2000, g)); p = rng.permutation(g); s = rng.choice([-1., 1.], g)
y = x[:, p] * s
t0 = time.time(); r = v.nearest_operator(x, y, np.arange(g), np.ones(g), [list(range(g))])
print("g=60:", time.time() - t0, "s", r["status"], (r["perm"] == p).all(), (r["sign"] == s).all(), len(r["changed"]),
      r["rounding_gap"])
print("OK")
g = v.obs_groups(TOY); n = v.obs_names(TOY)
print(g, n[:3])
assert g[-1] == [16, 17] and n[0] == "q[0] (left_shoulder)"
try:
    v.obs_groups("/nonexistent.toml")
except v.SpecError as e:
    print("SpecError:", e)
print("OK2")
