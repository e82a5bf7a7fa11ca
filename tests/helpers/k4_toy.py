"""The K4 toy spec of the group tests (tests/symmetry/test_generators.py, tests/methods/): four one-joint
legs fl, fr, hl, hr and a waist, mirrored left-right and front-hind, with its group's operators written out
by hand from the toy's geometry, not from the reader."""

K4 = '''
[task]
name = "k4-toy"
mode = "symmetric"
generator = "left-right"
group_order = 4

[[joints]]
name = "fl"
side = "L"
flip = 1
to = "fr"
[[joints]]
name = "fr"
side = "R"
flip = 1
to = "fl"
[[joints]]
name = "hl"
side = "L"
flip = 1
to = "hr"
[[joints]]
name = "hr"
side = "R"
flip = 1
to = "hl"
[[joints]]
name = "waist"
side = "L+R"
flip = -1
to = "waist"

[[obs]]
name = "v"
dim = 3
kind = "intrinsic"
flip = [1]
[[obs]]
name = "q"
dim = 5
kind = "intrinsic"
joints = true
[[obs]]
name = "target_l"
dim = 2
kind = "extrinsic"
flip = [1]
to = "target_r"
[[obs]]
name = "target_r"
dim = 2
kind = "extrinsic"
flip = [1]
to = "target_l"

[[generators]]
name = "front-hind"
joints = [
  { name = "fl", side = "L", flip = -1, to = "hl" },
  { name = "hl", side = "R", flip = -1, to = "fl" },
  { name = "fr", side = "L", flip = -1, to = "hr" },
  { name = "hr", side = "R", flip = -1, to = "fr" },
  { name = "waist", side = "L+R", flip = -1, to = "waist" },
]
obs = [
  { name = "target_r", flip = [0] },
  { name = "v", flip = [0] },
  { name = "target_l", flip = [0] },
]
'''

# x'[i] = sign[i] x[perm[i]] for each element e of the group, e = 0 the identity.
# Obs layout: v 0-2, q 3-7 (fl, fr, hl, hr, waist), target_l 8-9, target_r 10-11, one-hot 12-15.
# e = 1 left-right: y flips, l <-> r, the waist (a yaw) flips; e = 2 front-hind: x flips, legs f <-> h with
# F = -1, the waist flips; e = 3 both (a half-turn): diagonal legs swap (F = -1), the waist turns twice (+1).
ACT = [
    ([0, 1, 2, 3, 4], [1, 1, 1, 1, 1]),
    ([1, 0, 3, 2, 4], [1, 1, 1, 1, -1]),
    ([2, 3, 0, 1, 4], [-1, -1, -1, -1, -1]),
    ([3, 2, 1, 0, 4], [-1, -1, -1, -1, 1]),
]
OBS = [
    (list(range(16)), [1] * 16),
    ([0, 1, 2] + [4, 3, 6, 5, 7] + [10, 11, 8, 9] + [13, 12, 15, 14],
     [1, -1, 1] + [1, 1, 1, 1, -1] + [1, -1, 1, -1] + [1] * 4),
    ([0, 1, 2] + [5, 6, 3, 4, 7] + [8, 9, 10, 11] + [14, 15, 12, 13],
     [-1, 1, 1] + [-1, -1, -1, -1, -1] + [-1, 1, -1, 1] + [1] * 4),
    ([0, 1, 2] + [6, 5, 4, 3, 7] + [10, 11, 8, 9] + [15, 14, 13, 12],
     [-1, -1, 1] + [-1, -1, -1, -1, 1] + [-1, -1, -1, -1] + [1] * 4),
]
