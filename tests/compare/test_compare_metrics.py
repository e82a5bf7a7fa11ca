"""symrl.compare: metrics of §3.4 on synthetic curves with known answers, table and plot writers."""

import csv

import numpy as np
import pytest
from matplotlib.container import BarContainer

from symrl.compare import (
    Curves, Evaluation, Normaliser, csv_header, highest_reward, markdown_table,
    mean_std, method_colors, normalised_highest_reward, plot_evaluation, plot_highest_reward, plot_reward_curves,
    plot_steps_to_threshold, reference_return, run_details, steps_to_threshold, summary_table, table_header, write_csv,
    write_markdown, write_report,
)
from symrl.compare.report import UNRECORDED_CPU, sources_details
from symrl.stats import bootstrap_ci, bootstrap_mean_ci

BUDGET = 100


def ramp(peak: float, reach_at: int, t: int = BUDGET) -> np.ndarray:
    """[t]: linear from 0 at iteration 1 to ``peak`` at iteration ``reach_at`` (1-based), then flat."""
    it = np.arange(1, t + 1)
    return peak * np.minimum((it - 1) / (reach_at - 1), 1.0)


@pytest.fixture
def results():
    # PPO highest rewards 90, 100, 110 -> mean 100; returns start at 0 so R_ref = 0 (plain ratio)
    ppo = np.stack([ramp(90, 60), ramp(100, 80), ramp(110, 90)])
    sym = np.stack([ramp(120, 40), ramp(130, 50), ramp(125, 45)])
    aug = np.stack([ramp(80, 50), ramp(95, 50), ramp(60, 50)])  # never reaches 100
    return {"sym": sym, "ppo": ppo, "aug": aug}


def png_ok(path) -> bool:
    data = path.read_bytes()
    return len(data) > 1000 and data[:8] == b"\x89PNG\r\n\x1a\n"


# --- highest reward and normalisation ------------------------------------------------------------

def test_highest_reward_nan_aware():
    r = np.array([[np.nan, 1.0, 3.0, 2.0], [np.nan, np.nan, np.nan, np.nan], [-5.0, np.nan, -4.0, -6.0]])
    h = highest_reward(r)
    assert h[0] == 3.0 and np.isnan(h[1]) and h[2] == -4.0
    assert highest_reward(np.array([1.0, 7.0, 2.0])).tolist() == [7.0]  # one seed as [T]


def test_normalised_highest_reward_of_ppo_has_mean_one(results):
    v = normalised_highest_reward(results["ppo"], results["ppo"])
    assert np.mean(v) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(v, [0.9, 1.0, 1.1])
    np.testing.assert_allclose(normalised_highest_reward(results["sym"], results["ppo"]), [1.2, 1.3, 1.25])


def test_normalisation_shifts_negative_returns():
    # PPO's seeds start at -220, -200, -180 (median -200) and reach -50 on average
    ppo = np.stack([np.linspace(-220, -40, 10), np.linspace(-200, -50, 10), np.linspace(-180, -60, 10)])
    other = np.linspace(-190, -20, 10)[None]
    assert reference_return(ppo) == -200.0
    norm = Normaliser.from_curves(ppo)
    assert (norm.ref, norm.baseline_highest) == (-200.0, -50.0)
    np.testing.assert_allclose(normalised_highest_reward(other, ppo), [(-20 + 200) / 150])
    assert norm.raw_threshold(1.0) == -50.0 and norm.raw_threshold(0.5) == -125.0
    # positive starts keep the paper's plain ratio: R_ref = min(0, ...) = 0
    assert reference_return(np.array([[5.0, 10.0]])) == 0.0
    # the first *finite* return is the start
    assert reference_return(np.array([[np.nan, -3.0, 10.0]])) == -3.0
    # PPO did not improve on its median start (one log point per seed): its lowest return instead
    assert reference_return(np.array([[-80.0], [-90.0]])) == -90.0


def test_one_diverged_start_does_not_set_the_scale():
    # one PPO seed's first episode diverged (-1e6); the median start of the five seeds is -10
    ppo = np.stack([np.linspace(s, 100, 20) for s in (-12.0, -10.0, -8.0, -9.0, -1e6)])
    assert reference_return(ppo) == -10.0
    # the scale is PPO's alone: a method whose runs start far lower changes nothing
    rows = {r.method: r for r in summary_table({"ppo": ppo, "sym": np.linspace(-1e9, 120, 20)[None]}, 20)}
    assert rows["ppo"].normaliser.ref == -10.0
    assert rows["sym"].highest.mean == pytest.approx((120 + 10) / 110)


def test_normaliser_rejects_a_degenerate_baseline():
    with pytest.raises(ValueError, match="does not exceed"):
        Normaliser.from_curves(np.full((2, 5), -1.0))
    with pytest.raises(ValueError, match="no finite"):
        Normaliser.from_curves(np.full((2, 5), np.nan))


# --- steps-to-threshold --------------------------------------------------------------------------

def test_steps_to_threshold_known_iteration():
    # PPO mean highest = 100; a curve that first exceeds 90 at iteration 37 (1-based)
    curve = np.zeros(BUDGET)
    curve[35] = 89.0
    curve[36:] = 95.0
    assert steps_to_threshold(curve, 90.0, BUDGET) == 37 / BUDGET
    assert steps_to_threshold(curve, 100.0, BUDGET) == 1.0  # never reached
    assert steps_to_threshold(curve, 95.0, BUDGET) == 37 / BUDGET  # >= counts
    assert steps_to_threshold(curve, 90.0, 200) == 37 / 200  # curve shorter than the budget


def test_steps_to_threshold_nan_and_budget_and_iterations():
    curve = np.array([np.nan, np.nan, 5.0, 10.0])
    assert steps_to_threshold(curve, 1.0, 10) == 3 / 10
    assert steps_to_threshold(np.full(4, np.nan), -1e9, 10) == 1.0
    # logged every 10 iterations: entry k is after iteration 10(k+1)
    assert steps_to_threshold(curve, 10.0, 100, iterations=[10, 20, 30, 40]) == 0.4
    assert steps_to_threshold(curve, 10.0, 35, iterations=[10, 20, 30, 40]) == 1.0  # past the budget


def test_summary_table_thresholds(results):
    rows = {r.method: r for r in summary_table(results, BUDGET, task="toy")}
    assert list(rows) == ["ppo", "aug", "sym"]  # canonical order
    sym = rows["sym"]
    # sym seed 0: ramp to 120 over iterations 1..40 -> reaches f*100 at 1 + 39 * f*100/120
    exp0 = [np.ceil(1 + 39 * f * 100 / 120 - 1e-9) / BUDGET for f in (0.5, 0.75, 0.9, 1.0)]
    np.testing.assert_allclose([s.values[0] for s in sym.steps], exp0)
    # aug never reaches 100 % (its best seed peaks at 95)
    assert np.all(rows["aug"].steps[3].values == 1.0)
    assert rows["aug"].steps[3].mean == 1.0 and rows["aug"].steps[3].std == 0.0
    # PPO: the 100 % threshold is the mean (100): only seeds 1 (at iteration 80) and 2 reach it
    ppo100 = rows["ppo"].steps[3].values
    assert ppo100[0] == 1.0 and ppo100[1] == 80 / BUDGET and ppo100[2] < 1.0
    assert rows["ppo"].highest.mean == pytest.approx(1.0)
    np.testing.assert_allclose(rows["sym"].raw_highest.values, [120, 130, 125])


# --- spread over seeds ---------------------------------------------------------------------------

def test_mean_std_hand_computed():
    m, s = mean_std([1.0, 2.0, 4.0])
    assert m == pytest.approx(7 / 3)
    assert s == pytest.approx(np.sqrt(((1 - 7 / 3) ** 2 + (2 - 7 / 3) ** 2 + (4 - 7 / 3) ** 2) / 2))  # ddof=1
    m, s = mean_std([2.0, np.nan, 4.0])
    assert (m, s) == (3.0, pytest.approx(np.sqrt(2)))
    assert mean_std([5.0])[0] == 5.0 and np.isnan(mean_std([5.0])[1])
    assert np.std([0.21] * 5, ddof=1) > 0  # numpy's rounding residue, which a table would print
    assert mean_std([0.21] * 5) == (0.21, 0.0)
    assert all(np.isnan(mean_std([np.nan])))


def test_bootstrap_ci_contains_mean_and_is_deterministic():
    v = np.array([0.8, 1.0, 1.1, 0.95, 1.3])
    lo, hi = bootstrap_ci(v)
    assert lo < v.mean() < hi
    assert (lo, hi) == bootstrap_ci(v)
    assert v.min() <= lo and hi <= v.max()
    assert bootstrap_ci([3.0]) == (3.0, 3.0)
    assert bootstrap_ci([2.0, np.nan, 4.0]) == bootstrap_ci([2.0, 4.0])  # NaN seeds left out


def test_bootstrap_matches_direct_resampling():
    """The multiplicity shortcut equals nanquantile of the 10k resample means, column by column."""
    rng = np.random.default_rng(3)
    v = rng.standard_normal((5, 40))
    v[:, :2] = np.nan
    v[1, 10:15] = np.nan
    lo, hi = bootstrap_mean_ci(v)
    idx = np.random.default_rng(0).integers(0, 5, size=(10_000, 5))
    with np.errstate(invalid="ignore"), pytest.warns(RuntimeWarning):
        means = np.nanmean(v[idx], axis=1)
        ref = np.nanquantile(means, [0.025, 0.975], axis=0)
    np.testing.assert_allclose(lo, ref[0], atol=1e-12)
    np.testing.assert_allclose(hi, ref[1], atol=1e-12)
    assert np.all(np.isnan(lo[:2]))


# --- tables --------------------------------------------------------------------------------------

def test_markdown_writer(tmp_path, results):
    rows = summary_table(results, BUDGET, task="toy")
    path = write_markdown(rows, tmp_path / "t.md")
    lines = path.read_text().splitlines()
    assert lines[0] == "| " + " | ".join(table_header((0.5, 0.75, 0.9, 1.0))) + " |"
    assert lines[0] == "| Task | Method | Highest Reward (↑) | 50% | 75% | 90% | 100% |"
    body = [line for line in lines[2:] if line.startswith("|")]
    assert len(body) == 3  # one per method
    assert [c.strip() for c in body[0].split("|")[1:3]] == ["toy", "PPO"]
    # Sym has the best highest reward (bold), PPO is second (italic), Aug last (plain)
    cells = {line.split("|")[2].strip(): line.split("|")[3].strip() for line in body}
    assert cells["Sym"].startswith("**") and cells["PPO"].startswith("*") and not cells["PPO"].startswith("**")
    assert not cells["Aug"].startswith("*")
    assert cells["PPO"] == "*1 ± 0.1*"
    assert "R_ref" in markdown_table(rows) and "ddof=1" in markdown_table(rows)


def test_run_details_list_each_method_and_warn_of_mixed_hosts(tmp_path, results):
    amd, intel = "AMD EPYC, 2 cores, AVX2", "Intel Xeon, 2 cores, AVX-512"
    meta = {"methods": ["ppo", "sym", "aug"], "command": "symrl compare toy --seeds 3",
            "devices": dict.fromkeys(["ppo", "sym", "aug"], "cpu"), "cpus": dict.fromkeys(["ppo", "sym", "aug"], amd),
            "env_steps_per_s": {"ppo": 3118.3, "sym": 2487.0}, "versions": {"jax": "0.10.2"}, "python": "3.11.7"}
    text = run_details(meta)
    lines = text.splitlines()
    assert lines[0] == "## Run" and "`symrl compare toy --seeds 3`" in lines
    assert "| PPO | cpu | AMD EPYC, 2 cores, AVX2 | 3,118 |" in lines
    assert "| Aug | cpu | AMD EPYC, 2 cores, AVX2 | — |" in lines  # not finished: no speed yet
    assert "jax 0.10.2, Python 3.11.7." in lines and "Mixed hosts" not in text
    # one method on another instruction set: warned
    assert "**Mixed hosts**" in run_details({**meta, "cpus": {**meta["cpus"], "aug": intel}})
    assert "Mixed hosts" not in run_details({**meta, "cpus": {"ppo": amd}})  # the others' not recorded
    assert "Mixed hosts" in run_details({**meta, "cpus": {}, "devices": {**meta["devices"], "sym": "NVIDIA H100"}})
    # on one GPU model the host CPU does not matter; two GPU models do
    gpu = {**meta, "devices": dict.fromkeys(meta["methods"], "NVIDIA H100"), "cpus": {**meta["cpus"], "aug": intel}}
    assert "Mixed hosts" not in run_details(gpu)
    assert "Mixed hosts" in run_details({**gpu, "devices": {**gpu["devices"], "sym": "NVIDIA H200"}})
    # a folder written before per-method devices and host CPUs: the one device, no CPU column
    old = run_details({"methods": ["ppo", "sym"], "device": "NVIDIA H100", "env_steps_per_s": {"ppo": 1e6}})
    assert "| Method | Device | Env-steps/s |" in old and "| Sym | NVIDIA H100 | — |" in old
    # written after the tables
    md = write_markdown(summary_table(results, BUDGET, task="toy"), tmp_path / "t.md", appendix=text).read_text()
    assert md.index("R_ref") < md.index("## Run")
    assert md.endswith(text)


def test_sources_link_each_folder_and_warn_where_pooled_folders_ran_on_other_hosts(tmp_path):
    amd, intel = "cpu (AMD EPYC, 2 cores, AVX2)", "cpu (Intel Xeon, 2 cores, AVX-512)"
    sources = [{"folder": str(tmp_path / "a"), "seeds": [0, 1, 2], "hosts": [amd], "command": "symrl compare t",
                "left_out": ["aug"]},
               {"folder": str(tmp_path / "b"), "seeds": [3, 4], "hosts": [amd], "left_out": []}]
    text = sources_details(sources, tmp_path / "pooled", pooled=True)
    lines = text.splitlines()
    assert lines[0] == "## Sources"
    assert f"- [a](../a/compare.md); seeds 0–2; {amd}; left out: Aug: `symrl compare t`" in lines
    assert f"- [b](../b/compare.md); seeds 3–4; {amd}" in lines
    assert "Mixed hosts" not in text
    unrecorded = [{**sources[0], "hosts": [UNRECORDED_CPU]}, sources[1]]  # from before host CPUs were recorded
    assert "Mixed hosts" not in sources_details(unrecorded, tmp_path / "pooled", pooled=True)
    sources[1]["hosts"] = [amd, intel]
    assert "**Mixed hosts**: the pooled folders" in sources_details(sources, tmp_path / "pooled", pooled=True)
    # a summary's groups are normalised one by one, so their hosts may differ; a pooled group links
    # its summary, and its hosts are those of the folders it pooled
    text = sources_details([{"folder": str(tmp_path / "a"), "label": "a", "task": "t", "hosts": [amd]},
                            {"folder": str(tmp_path / "b"), "label": "b", "task": "t", "pooled": sources}], tmp_path)
    assert "Mixed hosts" not in text and f"- [b](b/summary.md); t; {amd}, {intel}" in text.splitlines()


def test_csv_writer(tmp_path, results):
    rows = summary_table(results, BUDGET, task="toy") + summary_table(
        {"ppo": results["ppo"], "sym": results["sym"]}, 2 * BUDGET, task="other")
    path = write_csv(rows, tmp_path / "t.csv")
    with path.open() as f:
        table = list(csv.reader(f))
    assert table[0] == csv_header((0.5, 0.75, 0.9, 1.0))
    assert table[0][:7] == ["Task", "Method", "Highest Reward (↑)", "50%", "75%", "90%", "100%"]
    assert {"highest_ci_low", "highest_ci_high", "steps_90_ci_low", "steps_100_ci_high"} <= set(table[0])
    assert [(r[0], r[1]) for r in table[1:]] == [
        ("toy", "PPO"), ("toy", "Aug"), ("toy", "Sym"), ("other", "PPO"), ("other", "Sym")]
    rec = dict(zip(table[0], table[1]))
    assert float(rec["highest_mean"]) == pytest.approx(1.0)
    assert float(rec["highest_ci_low"]) < 1.0 < float(rec["highest_ci_high"])
    assert float(rec["ppo_highest"]) == pytest.approx(100.0) and float(rec["r_ref"]) == 0.0


def test_a_method_stopped_before_the_budget_is_marked_partial(tmp_path, results):
    """A stopped compare: sym's curve ends at iteration 30 of 100; its row says so in every writer."""
    stopped = {"ppo": results["ppo"], "sym": Curves(results["sym"][:, :30])}
    rows = summary_table(stopped, BUDGET, task="toy")
    assert {r.method: r.trained for r in rows} == {"ppo": None, "sym": 30}
    text = markdown_table(rows)
    body = {line.split("|")[2].strip() for line in text.splitlines() if line.startswith("| ")}
    assert "Sym (30/100 it.)" in body and "PPO" in body
    assert "partial" in text and "Sym 30 of 100" in text
    assert "partial" not in markdown_table(summary_table(results, BUDGET, task="toy"))
    with write_csv(rows, tmp_path / "t.csv").open() as f:
        table = list(csv.DictReader(f))
    assert [r["iterations_trained"] for r in table] == ["100", "30"]


def test_evaluation_gives_return_per_step_and_its_table_and_csv_columns(tmp_path, results):
    """Two methods of equal return per step, one surviving twice as long; a third never evaluated."""
    ev = {"ppo": Evaluation.of(100, [400.0, 600.0], [100.0, 150.0]),
          "sym": Evaluation.of(80, [2000.0, 2400.0, np.nan], [500.0, 600.0, 0.0])}
    np.testing.assert_allclose(ev["ppo"].per_step.values, [4.0, 4.0])
    assert ev["ppo"].returns.mean == 500.0 and ev["ppo"].lengths.mean == 125.0
    # a seed whose evaluation gave no finite return or no step counts in no statistic
    assert ev["sym"].per_step.n == 2 and ev["sym"].returns.mean == 2200.0 and ev["sym"].lengths.n == 3
    rows = summary_table(results, BUDGET, task="toy", evaluations=ev)
    assert {r.method: r.evaluation for r in rows} == {"ppo": ev["ppo"], "aug": None, "sym": ev["sym"]}
    text = markdown_table(rows)
    header = "| Task | Method | Iteration | Eval return | Episode length | Return / step |"
    assert text.index(header) > text.index("R_ref")
    body = {line.split("|")[2].strip(): [c.strip() for c in line.split("|")[3:-1]]
            for line in text.split("Eval return")[1].splitlines() if line.startswith("| ")}
    # four-digit returns print whole, not as 2.2e+03
    assert body == {"PPO": ["100", "500 ± 141", "125 ± 35.4", "4 ± 0"], "Aug": ["—"] * 4,
                    "Sym": ["80", "2200 ± 283", "367 ± 321", "4 ± 0"]}
    assert "Eval return" not in markdown_table(summary_table(results, BUDGET, task="toy"))
    with write_csv(rows, tmp_path / "t.csv").open() as f:
        table = {r["Method"]: r for r in csv.DictReader(f)}
    assert table["Sym"]["eval_iteration"] == "80" and float(table["Sym"]["eval_length_mean"]) == pytest.approx(1100 / 3)
    assert float(table["PPO"]["eval_return_per_step_std"]) == 0.0
    assert table["Aug"]["eval_iteration"] == "" and table["Aug"]["eval_return_per_step_ci_high"] == ""


# --- plots ---------------------------------------------------------------------------------------

def test_plot_writers(tmp_path, results):
    curves = {m: Curves(r, env_steps=np.arange(1, BUDGET + 1) * 1024.0) for m, r in results.items()}
    curves["ppo"].returns[:, :3] = np.nan  # no episode finished yet
    rows = summary_table(curves, BUDGET, task="toy")
    plot_reward_curves({"toy": curves, "toy2": curves}, tmp_path / "curves.png")
    plot_highest_reward(rows, tmp_path / "highest.png")
    plot_steps_to_threshold(rows, tmp_path / "steps.png")
    for name in ("curves", "highest", "steps"):
        assert png_ok(tmp_path / f"{name}.png")
    paths = write_report(rows, None, tmp_path / "out")  # no curves: no curve plot
    assert set(paths) == {"markdown", "csv", "highest", "steps"}
    assert all(p.stat().st_size > 0 for p in paths.values())


def test_evaluation_plot_has_a_bar_per_evaluated_method_with_its_episode_length_and_ci_under_it(tmp_path, results):
    ev = {"ppo": Evaluation.of(100, [400.0, 600.0], [100.0, 150.0]),
          "sym": Evaluation.of(80, [2000.0, 2400.0], [500.0, 600.0]),
          "emlp": Evaluation.of(80, [900.0], [300.0])}  # one seed: no CI to print
    rows = summary_table({**results, "emlp": results["sym"]}, BUDGET, task="toy", evaluations=ev)  # aug: none
    ax = plot_evaluation(rows, tmp_path / "eval.png").axes[0]
    assert png_ok(tmp_path / "eval.png")
    heights = {c.get_label(): [b.get_height() for b in c] for c in ax.containers if isinstance(c, BarContainer)}
    assert heights == {"PPO": [500.0], "EMLP": [900.0], "Sym": [2200.0]}
    # two seeds: the resample means are the two lengths and their mean, so the 95% CI spans the two
    assert [t.get_text() for t in ax.get_xticklabels()] == ["125\n100–150", "300", "550\n500–600"]
    assert "95% CI" in ax.get_xlabel() and "after iteration 80, 100" in ax.get_xlabel()
    with pytest.raises(ValueError, match="no row has an evaluation"):
        plot_evaluation(summary_table(results, BUDGET, task="toy"))
    assert "evaluation" in write_report(rows, None, tmp_path / "out")  # beside the other figures


def test_legend_names_every_method_when_the_first_task_lacks_one(results):
    # an asymmetric task (no aug) first: its panel's legend would leave Aug out of the figure
    asym = {m: r for m, r in results.items() if m != "aug"}
    rows = summary_table(asym, BUDGET, task="asym") + summary_table(results, BUDGET, task="sym")
    for fig in (plot_steps_to_threshold(rows), plot_reward_curves({"asym": asym, "sym": results})):
        legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
        assert len(legends) == 1
        assert sorted(t.get_text() for t in legends[0].get_texts()) == ["Aug", "PPO", "Sym"]


def test_highest_reward_legend_fits_in_the_figure(tmp_path, results):
    # one task of six methods: a one-row legend was wider than the 4-inch figure and cut off
    six = {**results, "emlp": results["sym"], "marl": results["sym"], "mirror": results["aug"]}
    fig = plot_highest_reward(summary_table(six, BUDGET, task="toy"), tmp_path / "highest.png")  # laid out as saved
    box, page = fig.axes[0].get_legend().get_window_extent(), fig.bbox
    assert page.x0 <= box.x0 and box.x1 <= page.x1 and page.y0 <= box.y0 and box.y1 <= page.y1, (box, page)


def test_bars_of_a_partial_run_are_hatched_in_its_own_group_only(results):
    # two folders of one summary: sym stopped at 30 of 100 in "A" only; a "(partial)" on the
    # method's legend entry could not say which group's bar it meant
    stopped = {"ppo": results["ppo"], "sym": Curves(results["sym"][:, :30])}
    rows = summary_table(stopped, BUDGET, task="A") + summary_table(results, BUDGET, task="B")
    for fig in (plot_highest_reward(rows), plot_steps_to_threshold(rows)):
        hatched = {}
        for ax in fig.axes:
            for container in ax.containers:
                if isinstance(container, BarContainer):
                    flags = [bool(b.get_hatch()) for b in container]
                    if container.get_label() == "Sym":
                        hatched.setdefault(ax.get_title(), []).extend(flags)
                    else:
                        assert not any(flags), container.get_label()
        if len(fig.axes) == 1:  # highest reward: groups A and B on one axis
            assert hatched[""] == [True, False]
        else:  # steps: one panel a group, every threshold's bar of the stopped run
            assert all(hatched["A"]) and not any(hatched["B"])
        legend = next(ax.get_legend() for ax in fig.axes if ax.get_legend() is not None)
        labels = [t.get_text() for t in legend.get_texts()]
        assert "hatched: stopped before the budget" in labels and "Sym" in labels
    full = summary_table(results, BUDGET, task="B")
    legend = plot_highest_reward(full).axes[0].get_legend()
    assert all("stopped" not in t.get_text() for t in legend.get_texts())


def test_curve_of_a_stopped_run_ends_in_a_cross_and_says_so(results, tmp_path, monkeypatch):
    import symrl.compare.report as report

    stopped = {"ppo": results["ppo"], "sym": Curves(results["sym"][:, :30])}
    rows = summary_table(stopped, BUDGET, task="toy")
    seen = {}
    monkeypatch.setattr(report, "plot_reward_curves", lambda curves, path, **kw: seen.update(kw))
    report.write_report(rows, {"toy": stopped}, tmp_path)  # the report passes the stopped runs on
    assert seen == {"stopped": {"toy": {"sym": f"30/{BUDGET}"}}}
    monkeypatch.undo()
    fig = plot_reward_curves({"toy": stopped}, **seen)
    ax = fig.axes[0]
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    sym = lines[f"Sym (stopped at 30/{BUDGET} it)"]
    assert sym.get_marker() == "x" and list(sym.get_markevery()) == [29]
    assert lines["PPO"].get_marker() in ("None", "", None)
    assert f"Sym (stopped at 30/{BUDGET} it)" in [t.get_text() for t in ax.get_legend().get_texts()]


def test_reward_curves_label_env_steps_in_engineering_notation():
    # six-digit tick labels overlapped in a 4-inch panel (bimanual-handover's 51,200 steps)
    ppo = np.stack([np.linspace(0.0, 100.0, BUDGET)] * 3)
    fig = plot_reward_curves({"toy": {"ppo": Curves(ppo, env_steps=np.arange(1, BUDGET + 1) * 2048.0)}})
    fig.canvas.draw()
    labels = [t.get_text() for t in fig.axes[0].get_xticklabels() if t.get_text()]
    assert labels and all(len(s) <= 4 and s[-1] in "k0" for s in labels), labels


def test_reward_curves_axis_is_cut_above_a_diverged_episode():
    # PPO starts at 0 and reaches 100; one sym seed's first episode diverged to -1e6
    ppo = np.stack([np.linspace(0.0, 100.0, BUDGET)] * 3)
    sym = ppo.copy()
    sym[0, 0] = -1e6
    fig = plot_reward_curves({"toy": {"ppo": ppo, "sym": sym}})
    ax = fig.axes[0]
    assert ax.get_ylim()[0] == -50.0 and ax.get_ylim()[1] > 100.0  # R_ref - scale / 2
    assert any("axis cut at -50" in t.get_text() for t in ax.texts)
    # without the outlier the axis is matplotlib's own and says nothing
    ax = plot_reward_curves({"toy": {"ppo": ppo}}).axes[0]
    assert ax.get_ylim()[0] > -50.0 and not ax.texts


def test_method_colours_are_stable():
    a = method_colors(["sym", "ppo", "new"])
    b = method_colors(["ppo", "aug", "emlp", "marl", "sym", "mirror", "new"])
    assert a["sym"] == b["sym"] and a["ppo"] == b["ppo"] and a["new"] == b["new"]
    assert len(set(b.values())) == len(b)


def test_curves_container(tmp_path):
    c = Curves.stack([np.arange(5.0), np.arange(3.0)], env_steps=np.arange(5) * 10.0)
    assert c.returns.shape == (2, 5) and np.isnan(c.returns[1, 3:]).all()
    assert c.iterations.tolist() == [1, 2, 3, 4, 5]
    c.save(tmp_path / "c.npz")
    d = Curves.load(tmp_path / "c.npz")
    np.testing.assert_array_equal(d.returns, c.returns)
    np.testing.assert_array_equal(d.env_steps, c.env_steps)
    with pytest.raises(ValueError, match="env_steps"):
        Curves(np.zeros((2, 5)), env_steps=np.zeros(4))


def test_each_paper_task_names_a_printed_row_and_the_hyper_table_of_its_spec():
    """PAPER_TASKS against the task TOMLs: the paper's row exists in its table, and the TOML's
    ``[train]`` line cites the same hyper-parameter table; every task of the paper's own robots
    (cg-, op3-, a1-, bidex-) has an entry."""
    import re
    from pathlib import Path

    from symrl.compare.paper import PAPER_TASKS

    tasks = Path(__file__).resolve().parents[2] / "tasks"
    robots = {p.stem for p in tasks.glob("*.toml") if p.stem.split("-")[0] in ("cg", "op3", "a1", "bidex")}
    assert len(robots) == 13 and robots <= set(PAPER_TASKS)
    for task, paper in PAPER_TASKS.items():
        assert set(paper.rows) >= {"ppo", "sym"}, task
        line = next(ln for ln in (tasks / f"{task}.toml").read_text().splitlines() if ln.startswith("[train]"))
        assert re.search(rf"\b{paper.hyper}\b", line), (task, paper.hyper, line)
