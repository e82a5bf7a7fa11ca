"""Issue #51's user probe: bad inputs to `symrl audit` / `symrl train`, each run as a user would (a
fresh process), classified as handled cleanly or not.

Clean means: the expected exit status (2 for bad input, 3 for a run stopped by SIGTERM, 4 for a
diverged run, 0 where the input is fine and the readers must agree) and, for a non-zero status,
exactly one line on stderr (the
"Failed to import warp" lines that mujoco.mjx prints at import are not counted), no traceback,
no Rust panic, within the case's time limit.

    .venv/bin/python tests/helpers/probe_inputs.py            # every case, then the table
    .venv/bin/python tests/helpers/probe_inputs.py spec flag  # only the cases of these groups

Not collected by pytest (no ``test_`` prefix) and run by no test: run it by hand after a change to how input is read.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import stat
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from symrl.symmetry import standalone_text

ROOT = Path(__file__).resolve().parents[2]
SYMRL = [str(Path(sys.executable).with_name("symrl"))]  # the entry point a user runs
NOISE = ("Failed to import warp", "Failed to import mujoco_warp")
# a short training run: 2 iterations of 16 envs x 8 steps
SHORT = ["--iterations", "2", "--num-envs", "16", "--set", "unroll_length=8", "--no-progress", "--no-audit"]
TOY = standalone_text("toy-reach")  # with its robot's rows: the copies stand alone
NO_TOTALS = TOY.replace("total_obs = 16", "").replace("total_act = 4", "")


@dataclasses.dataclass
class Case:
    group: str
    name: str
    argv: list[str]
    expect: int = 2
    timeout: float = 120.0
    env: dict | None = None
    setup: object = None
    """callable(workdir) run before the case (writes the files it needs)."""
    check: object = None
    """callable(stdout, stderr) -> bool: an extra condition for a clean result."""
    teardown: object = None
    """callable() run after the case, whatever its result (stops what setup started)."""


@dataclasses.dataclass
class Outcome:
    case: Case
    rc: int | None
    lines: list[str]
    seconds: float
    clean: bool
    why: str


def stderr_lines(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if ln.strip() and not ln.startswith(NOISE)]


def run_case(case: Case, work: Path) -> Outcome:
    if case.setup is not None:
        try:
            case.setup(work)
        except Exception as e:  # noqa: BLE001 - a case that could not be set up is not clean
            if case.teardown is not None:
                case.teardown()
            return Outcome(case, None, [], 0.0, False, f"setup failed: {e}")
    env = {**os.environ, **(case.env or {})}
    t0 = time.monotonic()
    try:
        p = subprocess.run(case.argv, cwd=work, env=env, capture_output=True, text=True, timeout=case.timeout,
                           stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        return Outcome(case, None, [], time.monotonic() - t0, False, f"hangs (> {case.timeout:.0f} s)")
    finally:
        if case.teardown is not None:
            case.teardown()
    dt = time.monotonic() - t0
    lines = stderr_lines(p.stderr)
    why = ""
    if p.returncode != case.expect:
        why = f"exit {p.returncode}, expected {case.expect}"
    elif case.expect in (2, 3, 4) and len(lines) != 1:
        why = f"{len(lines)} stderr lines"
    elif any("Traceback" in ln or "panicked" in ln for ln in lines):
        why = "traceback"
    elif case.check is not None and not case.check(p.stdout, p.stderr):
        why = "check failed"
    if why and lines:
        why += ": " + lines[-1][:110]
    return Outcome(case, p.returncode, lines, dt, not why, why)


# --- spec files ------------------------------------------------------------------------------------------

def _write(name: str, data: bytes | str, mode: int | None = None):
    def setup(work: Path):
        p = work / name
        if isinstance(data, str):
            p.write_text(data)
        else:
            p.write_bytes(data)
        if mode is not None:
            p.chmod(mode)
    return setup


def _toy(*pairs: tuple[str, str], count: int = 1, text: str = TOY) -> str:
    """toy-reach.toml (or `text`) with each (old, new) replaced (the first `count` times)."""
    for old, new in pairs:
        assert old in text, old
        text = text.replace(old, new, count)
    return text


def _nested(depth: int) -> str:
    return TOY + "\n[extra]\nx = " + "[" * depth + "]" * depth + "\n"


def _many_blocks(n: int) -> str:
    head = TOY.split("# Observation blocks")[0].replace("total_obs = 16", "")
    rows = "".join(f'[[obs]]\nname = "b{i}"\ndim = 1\nkind = "intrinsic"\n' for i in range(n))
    return head + rows


def _cycle() -> str:
    # joints: left_shoulder -> right_shoulder -> left_elbow -> left_shoulder (a 3-cycle), right_elbow fixed
    t = TOY
    t = t.replace('side = "L"                         # "L", "R" or "L+R" (on the symmetry plane)\nflip = -1'
                  '                          # F_joint: +1 or -1\nto = "right_shoulder"',
                  'side = "L"\nflip = -1\nto = "right_shoulder"', 1)
    t = t.replace('name = "left_elbow"\nside = "L"\nflip = -1\nto = "right_elbow"',
                  'name = "left_elbow"\nside = "L"\nflip = -1\nto = "left_shoulder"', 1)
    t = t.replace('name = "right_shoulder"\nside = "R"\nflip = -1\nto = "left_shoulder"',
                  'name = "right_shoulder"\nside = "R"\nflip = -1\nto = "left_elbow"', 1)
    t = t.replace('name = "right_elbow"\nside = "R"\nflip = -1\nto = "left_elbow"',
                  'name = "right_elbow"\nside = "L+R"\nflip = 1\nto = "right_elbow"', 1)
    return t


def _fifo(work: Path):
    p = work / "fifo.toml"
    if not p.exists():
        os.mkfifo(p)


def _dir(work: Path):
    (work / "dir.toml").mkdir(exist_ok=True)


def _audit(name: str, expect: int = 2, timeout: float = 60) -> list:
    return dict(argv=SYMRL + ["audit", name, "--static"], expect=expect, timeout=timeout)


def spec_cases() -> list[Case]:
    big = 10**12
    out = [
        Case("spec", "invalid UTF-8 bytes", setup=_write("bad.toml", b'[task]\nname = "\xff\xfe"\n'),
             **_audit("bad.toml")),
        Case("spec", "UTF-16 text", setup=_write("u16.toml", TOY.encode("utf-16")), **_audit("u16.toml")),
        Case("spec", "binary", setup=_write("bin.toml", bytes(range(256)) * 8), **_audit("bin.toml")),
        Case("spec", "a directory", setup=_dir, **_audit("dir.toml")),
        Case("spec", "arrays nested 100k deep", setup=_write("deep.toml", _nested(100_000)), **_audit("deep.toml")),
        Case("spec", "a FIFO", setup=_fifo, **_audit("fifo.toml", timeout=20)),
        Case("spec", "empty file", setup=_write("empty.toml", ""), **_audit("empty.toml")),
        Case("spec", "missing file", **_audit("missing.toml")),
        Case("spec", "200k observation blocks", setup=_write("many.toml", _many_blocks(200_000)),
             **_audit("many.toml", timeout=120)),
        Case("spec", "dim = 10^12 (a block pair)",
             setup=_write("huge.toml", _toy(("dim = 2\n", f"dim = {big}\n"), count=2, text=NO_TOTALS)),
             **_audit("huge.toml")),
        Case("spec", "dim = i64::MAX (every plain block)",
             setup=_write("max.toml", _toy(("dim = 2\n", f"dim = {2**63 - 1}\n"), count=6,
                                                     text=NO_TOTALS)), **_audit("max.toml")),
        Case("spec", "flip index 10^12", setup=_write("flip.toml", _toy(("flip = [1] ", f"flip = [{big}] "))),
             **_audit("flip.toml")),
        Case("spec", "flip_period 10^12",
             setup=_write("period.toml", _toy(("flip = [1] ", f"flip_period = {big}\nflip = [1] "))),
             **_audit("period.toml")),
        Case("spec", "total_obs = -1", setup=_write("neg.toml", _toy(("total_obs = 16", "total_obs = -1"))),
             **_audit("neg.toml")),
        Case("spec", "3-cycle permutation: readers agree", setup=_write("cycle.toml", _cycle()),
             argv=SYMRL + ["audit", "cycle.toml", "--static"], expect=1, timeout=60,
             check=lambda out, err: "readers_agree" in out and "readers_agree_M_split_inv" not in
             " ".join(ln for ln in out.splitlines() if "FAIL" in ln)),
    ]
    if os.geteuid() != 0:  # root reads a file of mode 000
        out.append(Case("spec", "unreadable file", setup=_write("noread.toml", TOY, 0), **_audit("noread.toml")))
    return out


def _tasks(text: str):
    """A tasks folder holding a toy-reach.toml of `text` (for `symrl train toy-reach`)."""
    def setup(work: Path):
        d = work / "tasks"
        (d / "paper").mkdir(parents=True, exist_ok=True)
        (d / "toy-reach.toml").write_text(text)
    return setup


def train_cases() -> list[Case]:
    tr = SYMRL + ["train", "toy-reach", "--method", "ppo"]
    env = {"SYMRL_TASKS": "tasks"}
    tip6 = _toy(('name = "tip_l"\ndim = 2', 'name = "tip_l"\ndim = 3'), ('name = "tip_r"\ndim = 2',
                'name = "tip_r"\ndim = 3'), ("total_obs = 16", "total_obs = 18"))
    return [
        Case("spec", "spec obs size differs from the env (train)", tr + SHORT + ["--out", "r"], env=env,
             setup=_tasks(tip6)),
        # a spec of another size than the env is a failing audit row (exit 1), named in one line
        Case("spec", "spec obs size differs from the env (rollout audit)", SYMRL + ["audit", "toy-reach"], env=env,
             setup=_tasks(tip6), timeout=180, expect=1, check=lambda out, err: "spec_vs_env_size" in out),
        Case("spec", "[env] dt = nan", tr + SHORT + ["--out", "r"], env=env,
             setup=_tasks(_toy(("dt = 0.05", "dt = nan")))),
        Case("spec", "[env] episode_length = 0", tr + SHORT + ["--out", "r"], env=env,
             setup=_tasks(_toy(("episode_length = 50", "episode_length = 0")))),
    ]


def flag_cases() -> list[Case]:
    tr = SYMRL + ["train", "toy-reach", "--method", "ppo"] + SHORT

    def out_file(work: Path):
        (work / "afile").write_text("x")

    sets = ["gamma=nan", "max_grad_norm=nan", "obs_clip=nan", "gamma=2", "gamma=0", "clip=-1", "clip=0",
            "desired_kl=-1", "checkpoint_envs_mib=-1", "gae_lambda=1.5", "entropy_coef=nan", "value_coef=-1",
            "learning_rate=inf", "init_log_std=nan", "bounds_soft=0", "method=bogus", "num_envs=0"]
    out = [Case("flag", f"--set {s}", tr + ["--set", s, "--out", "r"]) for s in sets]
    out += [
        Case("flag", "--seed 2**64", tr + ["--seed", str(2**64), "--out", "r"]),
        Case("flag", "--seed -1", tr + ["--seed", "-1", "--out", "r"]),
        Case("flag", "--out an existing file", tr + ["--out", "afile"], setup=out_file),
        Case("flag", "--out /proc/x", tr + ["--out", "/proc/x"]),
        Case("flag", "--env episode_length=0", tr + ["--env", "episode_length=0", "--out", "r"]),
        Case("flag", "--env episode_length=-5", tr + ["--env", "episode_length=-5", "--out", "r"]),
        Case("flag", "--env dt=nan", tr + ["--env", "dt=nan", "--out", "r"]),
        Case("flag", "--time-limit nan", tr + ["--time-limit", "nan", "--out", "r"]),
        Case("flag", "--time-limit -1", tr + ["--time-limit", "-1", "--out", "r"]),
        Case("flag", "--iterations -1", SYMRL + ["train", "toy-reach", "--method", "ppo", "--iterations", "-1",
                                                 "--no-audit", "--out", "r"]),
    ]
    return out


# --- checkpoints -----------------------------------------------------------------------------------------

BASE = None  # a finished 2-iteration run folder, made once


def _base_run(root: Path) -> Path:
    global BASE
    if BASE is None:
        BASE = root / "base"
        subprocess.run(SYMRL + ["train", "toy-reach", "--method", "ppo", *SHORT, "--out", str(BASE),
                                "--set", "checkpoint_every=1"], check=True, capture_output=True)
    return BASE


def _corrupt(root: Path, how):
    def setup(work: Path):
        run = work / "r"
        if run.exists():
            shutil.rmtree(run)
        shutil.copytree(_base_run(root), run)
        ck = run / "checkpoint.msgpack"
        how(ck)
    return setup


def _truncate(ck: Path):
    ck.write_bytes(ck.read_bytes()[: ck.stat().st_size // 2])


def _garbage(ck: Path):
    ck.write_bytes(os.urandom(4096))


def _header(ck: Path):
    b = bytearray(ck.read_bytes())
    b[0] ^= 0xFF
    ck.write_bytes(bytes(b))


def _middle(ck: Path):
    b = bytearray(ck.read_bytes())
    m = len(b) // 2
    for i in range(m, m + 16):
        b[i] ^= 0x01
    ck.write_bytes(bytes(b))


def _as_dir(ck: Path):
    ck.unlink()
    ck.mkdir()


def _empty(ck: Path):
    ck.write_bytes(b"")


def checkpoint_cases(root: Path) -> list[Case]:
    res = SYMRL + ["train", "toy-reach", "--method", "ppo", *SHORT[:-1], "--iterations", "3", "--out", "r",
                   "--resume", "--set", "checkpoint_every=1"]
    return [Case("checkpoint", name, res, setup=_corrupt(root, how), timeout=180)
            for name, how in (("truncated", _truncate), ("garbage", _garbage), ("flipped header byte", _header),
                              ("16 flipped bytes in the middle", _middle), ("a directory", _as_dir),
                              ("empty", _empty))]


def diverge_cases() -> list[Case]:
    tr = SYMRL + ["train", "toy-reach", "--method", "ppo", *SHORT]
    blow = ["--set", "learning_rate=1e3", "--set", "lr_max=1e3", "--set", "desired_kl=0", "--set", "max_grad_norm=1e30"]
    return [Case("diverge", "learning rate that blows up", tr + blow + ["--out", "r"], expect=4, timeout=180)]


# --- one writer per run folder; SIGTERM ------------------------------------------------------------

SIGTERM_AT = [sys.executable, str(ROOT / "tests" / "helpers" / "_sigterm_at.py")]  # `symrl ...` sending itself SIGTERM


class _Writer:
    """A `symrl train` into ``<work>/r`` started by a case's setup, past its first iteration when the
    case runs; stopped (SIGTERM) by the teardown."""

    def __init__(self):
        self.proc = None

    def setup(self, work: Path):
        tr = SHORT[2:] + ["--iterations", "100000", "--out", "r"]
        self.proc = subprocess.Popen(SYMRL + ["train", "toy-reach", "--method", "ppo", *tr], cwd=work,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        csv, end = work / "r" / "metrics.csv", time.monotonic() + 300
        while not (csv.exists() and len(csv.read_text().splitlines()) >= 2):  # header and iteration 1
            if self.proc.poll() is not None or time.monotonic() > end:
                raise RuntimeError("the first writer did not start training")
            time.sleep(0.2)

    def teardown(self):
        if self.proc.poll() is None:
            self.proc.terminate()
            self.proc.wait(timeout=120)

    def named(self, out: str, err: str) -> bool:
        return f"PID {self.proc.pid}" in err


def _killed_run(work: Path):
    """``<work>/r``: a run SIGKILLed just after its final checkpoint: its lock file is left behind."""
    p = subprocess.run(SIGTERM_AT + ["--kill", "final checkpoint", "train", "toy-reach", "--method", "ppo", *SHORT,
                                     "--out", "r"], cwd=work, capture_output=True, timeout=300)
    if p.returncode != -9 or not (work / "r" / ".symrl.lock").exists():
        raise RuntimeError(f"the killed run: exit {p.returncode}")


def _dead_pid_lock(work: Path):
    (work / "r").mkdir()
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    (work / "r" / ".symrl.lock").write_text(dead.stdout)


class _Checkpointed:
    """check: the run folder's checkpoint loads and is at `iteration`; summary.json exists or not."""

    def __init__(self, iteration: int, summary: bool = False):
        self.iteration, self.summary, self.work = iteration, summary, None

    def setup(self, work: Path):
        self.work = work

    def check(self, out: str, err: str) -> bool:
        from symrl.train.checkpoint import read_checkpoint

        run = self.work / "r"
        return (read_checkpoint(run / "checkpoint.msgpack")["meta"]["iteration"] == self.iteration
                and (run / "summary.json").exists() is self.summary)


def writer_cases() -> list[Case]:
    tr = SYMRL + ["train", "toy-reach", "--method", "ppo", *SHORT]
    out = []
    for name, extra in (("another seed", ["--seed", "7"]), ("--resume", ["--resume"])):
        w = _Writer()
        out.append(Case("writer", f"second writer into a run folder ({name})", tr + ["--out", "r", *extra],
                        setup=w.setup, teardown=w.teardown, check=w.named, timeout=180))
    out.append(Case("writer", "stale lock: a dead PID in the lock file", tr + ["--out", "r"], expect=0,
                    setup=_dead_pid_lock, timeout=180,
                    check=lambda o, e: "taking over a stale lock left by PID" in e))
    out.append(Case("writer", "stale lock: --resume after a SIGKILLed train", tr + ["--out", "r", "--resume"],
                    expect=0, setup=_killed_run, timeout=300,
                    check=lambda o, e: "taking over a stale lock left by PID" in e))
    # SIGTERM sent at a chosen point of a 2-iteration run
    for point, iteration in (("last iteration", 2), ("final checkpoint", 2), ("final evaluation", 2), ("plot", 2),
                             ("summary.json", 2), ("iteration 1", 1)):
        c = _Checkpointed(iteration, summary=point == "summary.json")
        out.append(Case("sigterm", f"SIGTERM after {point}", SIGTERM_AT + [point, *tr[1:], "--out", "r"], expect=3,
                        setup=c.setup, check=c.check, timeout=180))
    return out


GROUPS = {"spec": lambda root: spec_cases() + train_cases(), "flag": lambda root: flag_cases(),
          "checkpoint": checkpoint_cases, "diverge": lambda root: diverge_cases(),
          "writer": lambda root: [c for c in writer_cases() if c.group == "writer"],
          "sigterm": lambda root: [c for c in writer_cases() if c.group == "sigterm"]}


def main(argv: list[str]) -> int:
    groups = argv or list(GROUPS)
    root = Path(tempfile.mkdtemp(prefix="symrl-probe-"))
    results: list[Outcome] = []
    try:
        for g in groups:
            for i, case in enumerate(GROUPS[g](root)):
                work = root / f"{g}{i}"
                work.mkdir()
                o = run_case(case, work)
                results.append(o)
                print(f"{'ok  ' if o.clean else 'FAIL'} {o.seconds:6.1f}s  [{g}] {case.name}"
                      + ("" if o.clean else f"  -- {o.why}"), flush=True)
    finally:
        for p in root.rglob("*"):  # the unreadable file
            if p.is_file() and not os.access(p, os.R_OK):
                p.chmod(stat.S_IRUSR | stat.S_IWUSR)
        shutil.rmtree(root, ignore_errors=True)
    print("\ngroup        cases  clean")
    for g in groups:
        rs = [o for o in results if o.case.group == g]
        print(f"{g:<12} {len(rs):>5}  {sum(o.clean for o in rs):>5}")
    print(f"{'all':<12} {len(results):>5}  {sum(o.clean for o in results):>5}")
    return 0 if all(o.clean for o in results) else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
