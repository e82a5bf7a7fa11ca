"""The `symrl._verify` binding: no Rust panic crosses it, and samples of any memory order give one
result.

A panic inside the verifier reached Python as pyo3's PanicException, a BaseException that passes
`except Exception` (and `symrl audit`'s one-line error handling) and ends the CLI with a traceback.
Every entry point now returns the module's `VerifyError` instead, one line; the inputs below are
ones that once panicked (capacity overflow, an index out of range, a 320 GB allocation).
"""

import numpy as np
import pytest

v = pytest.importorskip("symrl._verify")

_X = np.zeros((4, 2))
_N = 200_000
FORMER_PANICS = {
    "two_sample_check, 2**62 permutations": lambda: v.two_sample_check("x", _X, _X + 1, permutations=2**62),
    "two_sample_check, 2**64 - 1 permutations": lambda: v.two_sample_check("x", _X, _X + 1, permutations=2**64 - 1),
    "check_operators, 200,000 entries": lambda: v.check_operators(
        np.arange(_N), np.ones(_N), np.arange(2), np.ones(2), np.arange(1)),
}


@pytest.mark.parametrize("case", sorted(FORMER_PANICS))
def test_an_input_that_once_panicked_is_a_one_line_verify_error(case):
    try:
        FORMER_PANICS[case]()
    except v.VerifyError as e:
        assert str(e) and "\n" not in str(e)
    except BaseException as e:  # noqa: BLE001 - PanicException derives from BaseException only
        pytest.fail(f"{type(e).__module__}.{type(e).__name__} crossed the binding: {e}")
    else:
        pytest.fail("accepted")


def _orders(x):
    """`x` as C, Fortran and strided (every other row of a larger array) arrays."""
    wide = np.repeat(x, 2, axis=0)
    return {"C": np.ascontiguousarray(x), "F": np.asfortranarray(x), "strided": wide[::2]}


def test_every_memory_order_gives_the_c_order_result():
    rng = np.random.default_rng(3)
    b = rng.normal(size=(300, 13))
    a = b + 1e-4 * rng.normal(size=b.shape)
    a[17, 5] += 0.4
    names = [f"e{j}" for j in range(13)]
    ref = v.paired_check("p", a, b, 1e-3, names, rtol=1e-3, max_rate=0.01, alpha=0.01).to_dict()
    assert ref["passed"] and [o[:2] for o in ref["outliers"]] == [(17, 5)] and ref["worst"][0][0] == "e5"
    x, y = rng.normal(size=(120, 13)), rng.normal(size=(100, 13)) + 0.3
    ref2 = v.two_sample_check("t", x, y, permutations=50, seed=1).to_dict()
    perm = np.array([1, 0] + list(range(2, 13)))
    sign = np.ones(13)
    sign[4] = -1.0
    groups = [[0, 1], [2, 3, 4]]
    ref3 = v.nearest_operator(x, x[:, perm] * sign, perm, np.ones(13), groups)
    assert ref3["changed"] == [(4, 4, 1.0, 4, -1.0)]
    for (ka, oa), (kb, ob) in zip(_orders(a).items(), _orders(b).items()):
        got = v.paired_check("p", oa, ob, 1e-3, names, rtol=1e-3, max_rate=0.01, alpha=0.01).to_dict()
        assert got == ref, ka
        for kc, oc in _orders(b).items():  # mixed orders: the tiled path
            assert v.paired_check("p", oa, oc, 1e-3, names, rtol=1e-3, max_rate=0.01).residual == ref["residual"]
    for k, (ox, oy) in enumerate(zip(_orders(x).values(), _orders(y).values())):
        assert v.two_sample_check("t", ox, oy, permutations=50, seed=1).to_dict() == ref2, k
        mirrored = np.asfortranarray(x[:, perm] * sign) if k else x[:, perm] * sign
        got = v.nearest_operator(ox, mirrored, perm, np.ones(13), groups)
        assert {key: val for key, val in got.items() if key not in ("perm", "sign")} == \
            {key: val for key, val in ref3.items() if key not in ("perm", "sign")}
        assert (got["perm"] == ref3["perm"]).all() and (got["sign"] == ref3["sign"]).all()


def test_paired_check_options_are_keywords():
    a = np.zeros((3, 2))
    assert v.paired_check("x", a, a + 0.05, 0.1).passed
    assert v.paired_check("x", a, a + 1.0, 0.1, rtol=1.0).passed
    with pytest.raises(TypeError, match="unexpected keyword argument 'rtl'"):
        v.paired_check("x", a, a, 0.1, rtl=1.0)
    with pytest.raises(v.VerifyError, match="max_rate must lie in"):
        v.paired_check("x", a, a, 0.1, max_rate=1.5)
    assert "rtol=0.0" in v.paired_check.__text_signature__
