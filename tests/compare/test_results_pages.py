"""The results pages cannot rot: docs/results.md, results/README.md and the README's results block are
what `python -m symrl.compare.pages` makes of the folders under results/ (as docs/cli.md is the
--help output), and every folder's name says the task, backend, envs and iterations its files hold."""

import json
import shutil

import pytest

from symrl.compare import pages

ROOT = pages.ROOT


def test_committed_pages_match_the_folders():
    stale = [str(p.relative_to(ROOT)) for p, text in pages.render_all().items() if p.read_text() != text]
    assert not stale, f"{stale} out of date: run {pages.COMMAND}"


def test_every_folder_is_indexed_and_every_task_has_a_section():
    budgets = pages.load_results(ROOT / "results")
    index = (ROOT / "results" / "README.md").read_text()
    results = (ROOT / "docs" / "results.md").read_text()
    assert all(f"| {b.name} (" in index for b in budgets)
    assert all(f"## {t}\n" in results for t in {b.task for b in budgets})
    for b in budgets:  # five bullets at most per task
        if b is pages.largest(budgets, b.task):
            assert 1 <= len(pages.findings(b, pages.PAPER_TASKS.get(b.task))) <= 5


def _budget(tmp_path, name="humanoid-run-gpu4096-150"):
    """A copy of the GPU folder's one seed group under tmp_path/results/<name>/seeds0-4."""
    src = ROOT / "results" / "humanoid-run-gpu4096-150" / "seeds0-4"
    dst = tmp_path / "results" / name / "seeds0-4"
    shutil.copytree(src, dst)
    return dst.parent


def test_a_budget_with_an_unfinished_group_and_no_pool(tmp_path):
    """What the GPU runs leave while they land: one finished group, one begun (compare.json, no table)."""
    budget = _budget(tmp_path)
    begun = budget / "seeds5"
    begun.mkdir()
    meta = json.loads((budget / "seeds0-4" / "compare.json").read_text())
    (begun / "compare.json").write_text(json.dumps({**meta, "seed": 5, "seeds": 1, "complete": False}))
    (b,) = pages.load_results(tmp_path / "results")
    assert b.seeds == [0, 1, 2, 3, 4] and [g.path.name for g in b.outside] == ["seeds5"]
    text = pages.render_results([b], tmp_path)
    assert "Not in this table yet: seeds5." in text and "seeds 0–4 (5)" in text
    block = pages.render_readme_block([b], tmp_path)
    assert "| Sym | 1.35 ± 0.142 |" in block and "seeds0-4/compare_curves.png" in block


@pytest.mark.parametrize("name,words", [
    ("humanoid-run-gpu4096", "not a <task>-<cpu|gpu><envs>-<iterations> folder name"),
    ("humanoid-run-gpu4096-1000", "iterations 150, the folder name says 1000"),
    ("humanoid-run-gpu64-150", "num_envs 4096, the folder name says 64"),
])
def test_a_folder_whose_name_disagrees_is_refused(tmp_path, name, words):
    _budget(tmp_path, name)
    with pytest.raises(pages.ResultsFolderError, match=words.replace("|", r"\|").replace("<", ".").replace(">", ".")):
        pages.load_results(tmp_path / "results")


def test_merge_methods_and_percent():
    cmds = ["symrl compare t --methods ppo --seeds 2 --out r/s0-1",
            "symrl compare t --methods sym,ppo --seeds 2 --out r/s0-1",
            "symrl compare t --methods marl --seeds 2 --seed 2 --out r/s2-3",
            "symrl summary --pool r/s0-1 r/s2-3 --out r"]
    assert pages.merge_methods(cmds) == ["symrl compare t --methods ppo,sym --seeds 2 --out r/s0-1",
                                         "symrl compare t --methods marl --seeds 2 --seed 2 --out r/s2-3",
                                         "symrl summary --pool r/s0-1 r/s2-3 --out r"]
    assert [pages._percent(f) for f in (1.0, 0.15, 0.153, 0.015, 0.0012)] == ["100%", "15%", "15%", "1.5%", "0.12%"]


def test_a_robot_task_shows_its_table_from_three_seeds_and_leads_the_page(tmp_path):
    """op3-locomotion's GPU folder with one seed: listed as in progress, no table; the robots come first."""
    src = ROOT / "results" / "op3-locomotion-gpu4096-1500"
    shutil.copytree(src, tmp_path / "results" / src.name)
    _budget(tmp_path)
    run, op3 = sorted(pages.load_results(tmp_path / "results"), key=lambda b: b.task)
    assert pages.is_robot("op3-locomotion") and pages.is_robot("bidex-lift-underarm") and not pages.is_robot(run.task)
    assert pages.seed_count(op3) == 1 and pages.largest([op3], op3.task, min_seeds=3) is None
    assert [b.task for b in pages.load_results(tmp_path / "results")] == ["op3-locomotion", "humanoid-run"]
    text = pages.render_results([op3, run], tmp_path)
    section = text.split("## op3-locomotion\n", 1)[1].split("## humanoid-run\n", 1)[0]
    assert "In progress: [op3-locomotion-gpu4096-1500]" in section and "seeds so far (PPO 1, Sym 1)" in section
    assert "| PPO |" not in section and "| PPO |" in text.split("## humanoid-run\n", 1)[1]


def test_the_readme_shows_the_first_task_with_ppo_sym_and_marl_on_five_seeds(tmp_path, monkeypatch):
    (b,) = pages.load_results(_budget(tmp_path).parent)  # humanoid-run: ppo and sym on 5 seeds, no marl
    monkeypatch.setattr(pages, "README_TASKS", ("humanoid-run", "toy-reach"))
    assert pages.readme_budget([b]) is None  # not qualified, and the fallback has no GPU table
    monkeypatch.setattr(pages, "README_METHODS", ("ppo", "sym"))
    assert pages.readme_budget([b]) is b
    monkeypatch.setattr(pages, "README_SEEDS", 6)
    assert pages.readme_budget([b]) is None
    monkeypatch.setattr(pages, "README_TASKS", ("cg-humanoid-run", "humanoid-run"))
    assert pages.readme_budget([b]) is b  # the fallback


def test_a_budgets_policies_are_passed_by_as_a_group_and_shown_in_a_table(tmp_path):
    """policies/ (bench/gpu_queue.py's export_policies) is not a seed group; its index.json and a
    sim2sim record give the table's row: returns as mean ± std, the fall rate, and per foot pair the
    circular mean of the episodes' phase offsets (0.9 and 0.1 -> 0.0; 0.5 and none -> 0.5)."""
    budget = _budget(tmp_path)
    policies = budget / pages.POLICIES
    policies.mkdir()
    (policies / "sym.onnx").write_bytes(b"x" * 2048)
    (policies / "ppo.onnx").write_bytes(b"x" * 1024)
    (policies / "index.json").write_text(json.dumps({
        "ppo": {"group": "seeds0-4", "seed": 1, "iteration": 150, "best_return": 1.0, "onnx_bytes": 1024},
        "sym": {"group": "seeds0-4", "seed": 3, "iteration": 150, "best_return": 2.0, "onnx_bytes": 2048}}))
    gait = [{"offsets": [0.9, 0.5]}, {"offsets": [0.1, None]}]
    (policies / "sym.sim2sim.json").write_text(json.dumps({
        "iteration": 150, "mjx": {"return_mean": 1234.4, "return_std": 5.6},
        "sim2sim": {"episodes": 8, "return_mean": 1100.0, "return_std": 30.2, "fall_rate": 0.125, "gait": gait}}))
    (b,) = pages.load_results(tmp_path / "results")
    assert [g.path.name for g in b.groups] == ["seeds0-4"]
    text = pages.render_results([b], tmp_path)
    link = "../results/humanoid-run-gpu4096-150/policies"
    assert f"| PPO | 1 | [ppo.onnx]({link}/ppo.onnx) (1 kB) | not run yet |" in text
    assert (f"| Sym | 3 | [sym.onnx]({link}/sym.onnx) (2 kB) | 1234 ± 6 | "
            "1100 ± 30 (8 episodes) | 0.12 | 0.00, 0.50 |") in text
