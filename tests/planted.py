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
