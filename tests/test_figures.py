"""Figures and results table on hand-made run directories with known returns."""

import csv
import json
import math
import os

import numpy as np
import pytest

from hyperjax import figures
from hyperjax.runio import METRIC_COLUMNS

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
DIRECTIONS = ("+x", "-x", "+y", "-y")
STEPS = (0, 1_000_000, 2_000_000)
# hlp on -y: seed 0 crosses 6000 at 1M, seed 1 at 2M, seed 2 never.
HLP_MINUS_Y = {0: (0.0, 6000.0, 6500.0), 1: (0.0, 5000.0, 6100.0), 2: (0.0, 3000.0, 4000.0)}


def hlp_returns(direction, seed):
  if direction == "-y":
    return HLP_MINUS_Y[seed]
  k = DIRECTIONS.index(direction)
  # Linear: seed 0 on +x is 0, 1000, 2000 at 0, 1M, 2M (mean return over training 1000).
  return tuple(1000.0 * j + 100.0 * seed + 10.0 * k for j in range(3))


def finetune_returns(direction, seed):
  return (500.0 + 50 * seed, 800.0 + 50 * seed, 1200.0 + 50 * seed)   # never reaches 6000


def write_run(path, kind, rows):
  os.makedirs(path)
  with open(os.path.join(path, "config.json"), "w") as f:
    json.dump({"kind": kind, "config": {"episode_length": 1000, "steps": 2_000_000},
               "environment": {"device": "cpu", "date": "2025-01-01", "jax": "0.0"}}, f)
  with open(os.path.join(path, "metrics.csv"), "w") as f:
    writer = csv.DictWriter(f, METRIC_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for i, row in enumerate(rows):
      last = i + 1 == len(rows) or rows[i + 1]["seed"] != row["seed"]
      full = dict(eval_return_stderr=1.0, eval_speed=1.0, eval_task_velocity=1.0,
                  eval_length=1000, critic_loss="" if last else 0.5,
                  actor_loss="" if last else -1.0, q=10.0, train_reward=1.0, wall_s=float(i))
      full.update(row)
      writer.writerow(full)


def row(method, direction, seed, steps, ret):
  return dict(method=method, direction=direction, seed=seed, env_steps=steps, eval_return=ret)


@pytest.fixture
def runs_root(tmp_path):
  root = tmp_path / "runs"
  pretrain = {0: (0.0, 2000.0, 4000.0, 6000.0, 7000.0), 1: (0.0, 1000.0, 2000.0, 3000.0, 4000.0)}
  write_run(str(root / "pretrain-a"), "pretrain",
            [row("pretrain", "any", s, 1_000_000 * j, r) for s, rs in pretrain.items()
             for j, r in enumerate(rs)])
  rows = []
  for d in DIRECTIONS:
    for s in range(3):
      rows += [row("hlp", d, s, t, r) for t, r in zip(STEPS, hlp_returns(d, s))]
      rows += [row("finetune", d, s, t, r) for t, r in zip(STEPS, finetune_returns(d, s))]
      rows += [row("zeroshot", d, s, t, 300.0) for t in (0, 2_000_000)]
  write_run(str(root / "transfer-a"), "transfer", rows)
  return root


def read_results(path):
  with open(path) as f:
    return {(r["section"], r["method"], r["direction"]): r for r in csv.DictReader(f)}


def check_png(path):
  import matplotlib
  matplotlib.use("Agg")
  import matplotlib.image
  with open(path, "rb") as f:
    assert f.read(8) == PNG_MAGIC
  image = matplotlib.image.imread(path)
  assert image.ndim == 3 and image.shape[2] in (3, 4)
  assert image.shape[0] > 300 and image.shape[1] > 500
  return image.shape


def test_make_figures_writes_pngs_and_table(runs_root, tmp_path):
  out = tmp_path / "figs"
  written = figures.make_figures(None, str(out), root=str(runs_root))
  names = sorted(os.path.basename(p) for p in written)
  assert names == ["differences.csv", "figure2_pretrain.png", "figure3_transfer.png",
                   "results.csv", "results.md"]
  for p in written:
    assert os.path.getsize(p) > 0
  check_png(out / "figure2_pretrain.png")
  h, w, _ = check_png(out / "figure3_transfer.png")
  assert h > 500   # a 2 x 2 grid of panels

  results = read_results(out / "results.csv")
  cell = results[("transfer", "hlp", "+x")]
  assert cell["seeds"] == "3"
  # Seeds 0, 1, 2 are 0/1000/2000 shifted by 100 * seed.
  assert float(cell["final_return_mean"]) == pytest.approx(2100.0)
  assert float(cell["jumpstart_mean"]) == pytest.approx(100.0)
  assert float(cell["auc_mean"]) == pytest.approx(1100.0)
  for q in ("final_return", "auc", "jumpstart"):
    low, mean, high = (float(cell[f"{q}_{s}"]) for s in ("ci_low", "mean", "ci_high"))
    # Student's t: each quantity's seeds are 100 apart (s.d. 100), 2 dof: +- 4.303 * 100 / sqrt(3).
    assert (low, high) == pytest.approx((mean - 248.4138, mean + 248.4138)), q

  minus_y = results[("transfer", "hlp", "-y")]
  assert minus_y["threshold_reached"] == "2"
  assert float(minus_y["steps_to_threshold_median"]) == pytest.approx(1_500_000)
  never = results[("transfer", "finetune", "-y")]
  assert never["threshold_reached"] == "0" and never["steps_to_threshold_median"] == ""

  zeroshot = results[("transfer", "zeroshot", "+y")]   # no variance over seeds: CI is the value
  assert float(zeroshot["final_return_ci_low"]) == float(zeroshot["final_return_ci_high"]) == 300.0

  pretrain = results[("pretrain", "pretrain", "any")]
  assert pretrain["seeds"] == "2"
  assert float(pretrain["final_return_mean"]) == pytest.approx(5500.0)
  assert pretrain["threshold_reached"] == "1"
  assert float(pretrain["steps_to_threshold_median"]) == pytest.approx(3_000_000)

  md = (out / "results.md").read_text()
  assert "| -y | hlp | 3 |" in md and "2/3 seeds reached; median 1,500,000" in md
  assert "| -y | finetune | 3 |" in md and "not reached (0/3 seeds)" in md
  assert "## Pretraining" in md and "1/2 seeds reached; median 3,000,000" in md
  # 4 directions x 3 methods, then the hlp - finetune difference in each direction.
  assert sum(line.startswith("| +") or line.startswith("| -") for line in md.splitlines()) == 16

  # hlp against fine-tuning, paired by seed: on +x the finals are 2000/2100/2200 against
  # 1200/1250/1300 (differences 800/850/900) and the AUCs 1000/1100/1200 against 825/875/925
  # (175/225/275): each s.d. 50, so t's interval is the mean +- 4.303 * 50 / sqrt(3) = 124.2.
  with open(out / "differences.csv") as f:
    diffs = {(r["method"], r["direction"]): r for r in csv.DictReader(f)}
  assert set(diffs) == {("hlp", d) for d in DIRECTIONS}   # not finetune, not zeroshot
  plus_x = diffs[("hlp", "+x")]
  assert plus_x["baseline"] == "finetune"
  assert (plus_x["seeds"], plus_x["baseline_seeds"]) == ("3", "3")
  assert plus_x["paired"] == "True"
  for q, diff in (("final_return", 850.0), ("auc", 225.0)):
    low, mean, high = (float(plus_x[f"{q}_{s}"]) for s in ("diff_ci_low", "diff", "diff_ci_high"))
    assert (low, mean, high) == pytest.approx((diff - 124.2068, diff, diff + 124.2068)), q
    assert float(plus_x[f"{q}_p_above"]) == 1.0
  assert float(diffs[("hlp", "-y")]["final_return_diff"]) == pytest.approx(5533.3333 - 1250.0)
  assert "| +x | hlp | finetune | 3 paired | +850.0 [" in md and "| 1.00 | +225.0 [" in md
  # On -y the AUC differences 3800/3150/1575 (s.d. 1144) give 2842 +- 2842: just level.
  assert md.count("ahead / ahead |") == 3 and "## Differences from fine-tuning" in md
  assert md.splitlines()[[line.startswith("| -y | hlp | finetune") for line in
                          md.splitlines()].index(True)].endswith("| ahead / level |")


def test_seed_quantities_by_hand():
  linear = figures.Curve("r", "hlp", "+x", 0, np.array([0.0, 1e6, 2e6]),
                         np.array([0.0, 1000.0, 2000.0]))
  assert figures.auc(linear) == pytest.approx(1000.0)
  assert figures.jumpstart(linear) == 0.0 and figures.final_return(linear) == 2000.0
  # Uneven spacing: trapezoid area 1 + 4 over span 3, not the mean of the points (4/3).
  uneven = figures.Curve("r", "hlp", "+x", 0, np.array([0.0, 1.0, 3.0]), np.array([0.0, 2.0, 2.0]))
  assert figures.auc(uneven) == pytest.approx(5.0 / 3.0)
  assert figures.steps_to_threshold(uneven, threshold=2.0) == 1.0
  assert figures.steps_to_threshold(uneven, threshold=2.5) is None


def test_t_interval_of_the_mean_by_hand_and_its_edge_cases():
  mean, low, high = figures.t_mean_ci([1.0, 2.0, 3.0, 10.0])   # s.d. 4.0825, 3 dof: t 3.1824
  assert mean == 4.0 and (low, high) == pytest.approx((4 - 3.182446 * 4.082483 / 2,
                                                       4 + 3.182446 * 4.082483 / 2))
  mean, low, high = figures.t_mean_ci([5.0])
  assert mean == 5.0 and math.isnan(low) and math.isnan(high)
  assert figures.t_mean_ci([2.0, 2.0, 2.0]) == (2.0, 2.0, 2.0)
  assert all(math.isnan(v) for v in figures.t_mean_ci([]))


def test_bootstrap_edge_cases():
  mean, low, high = figures.bootstrap_mean_ci([5.0])
  assert mean == 5.0 and math.isnan(low) and math.isnan(high)
  assert figures.bootstrap_mean_ci([2.0, 2.0, 2.0]) == (2.0, 2.0, 2.0)
  mean, low, high = figures.bootstrap_mean_ci([1.0, 2.0, 3.0, 10.0])
  assert low <= mean <= high and low < high


def test_difference_and_probability_of_improvement_by_hand():
  t2, t4 = 4.302652729911275, 2.7764451051977987   # Student's t, 97.5% point, 2 and 4 dof
  # Welch: [0, 1] against [5, 6], each variance 0.5, so the standard error is sqrt(0.25 + 0.25)
  # and Welch-Satterthwaite gives 0.25 / (2 * 0.0625) = 2 degrees of freedom.
  diff, low, high = figures.difference_ci([0.0, 1.0], [5.0, 6.0])
  assert diff == -5.0 and (low, high) == pytest.approx((-5 - t2 * 0.5 ** 0.5, -5 + t2 * 0.5 ** 0.5))
  # Paired: differences 800, 850, 900 have s.d. 50, so the standard error is 50 / sqrt(3).
  diff, low, high = figures.difference_ci([2000.0, 2100.0, 2200.0], [1200.0, 1250.0, 1300.0],
                                          paired=True)
  assert diff == 850.0 and (low, high) == pytest.approx((850 - t2 * 50 / 3 ** 0.5,
                                                         850 + t2 * 50 / 3 ** 0.5))
  # Welch with one constant sample: the other's variance alone, its n - 1 = 4 dof.
  diff, low, high = figures.difference_ci([1.0, 2.0, 3.0, 4.0, 5.0], [3.0, 3.0])
  assert diff == 0.0 and (low, high) == pytest.approx((-t4 * 0.5 ** 0.5, t4 * 0.5 ** 0.5))
  assert figures.difference_ci([3.0, 3.0], [1.0, 1.0, 1.0]) == (2.0, 2.0, 2.0)
  assert figures.difference_ci([3.0, 4.0], [1.0, 2.0], paired=True) == (2.0, 2.0, 2.0)
  diff, low, high = figures.difference_ci([4.0], [1.0, 2.0])
  assert diff == 2.5 and math.isnan(low) and math.isnan(high)
  assert all(math.isnan(v) for v in figures.difference_ci([], [1.0, 2.0]))
  with pytest.raises(ValueError, match="paired samples of 2 and 3 values"):
    figures.difference_ci([1.0, 2.0], [1.0, 2.0, 3.0], paired=True)
  # [1, 2, 3] against [2, 2, 2]: 3 pairs above, 3 tied (half each), 3 below: 4.5 / 9.
  assert figures.probability_of_improvement([1.0, 2.0, 3.0], [2.0, 2.0, 2.0]) == 0.5
  assert figures.probability_of_improvement([1.0, 4.0], [2.0, 3.0, 5.0]) == pytest.approx(2 / 6)
  assert math.isnan(figures.probability_of_improvement([1.0], []))


def test_each_method_is_compared_with_fine_tuning_at_its_anchor_weight():
  present = {"finetune", "finetune-anchor0.4", "finetune-anchor1e-05", "x/tr: finetune"}
  assert figures.baseline_of("hlp-anchor0.4", present) == "finetune-anchor0.4"
  assert figures.baseline_of("hlp-anchor1e-05", present) == "finetune-anchor1e-05"
  assert figures.baseline_of("hlp-lora", present) == "finetune"
  assert figures.baseline_of("mixture", present) == "finetune"
  assert figures.baseline_of("x/tr: hlp", present) == "x/tr: finetune"   # the same run's first
  assert figures.baseline_of("y/tr: hlp", present) == "finetune"
  assert figures.baseline_of("hlp-anchor0.2", present) is None   # no fine-tuning at 0.2
  for method in ("finetune", "finetune-anchor0.4", "x/tr: finetune", "zeroshot"):
    assert figures.baseline_of(method, present) is None
  assert figures.baseline_of("hlp", {"scratch", "zeroshot"}) is None

  def curve(method, seed, final):
    return figures.Curve("r", method, "-x", seed, np.array([0.0, 1.0]), np.array([0.0, final]))
  # Paired by seed: hlp's differences -5, -5 (behind, the interval a point), scratch's +0.5, -0.5
  # (level: 0 +- 12.7 * 0.5 on 1 dof); mixture holds seeds 1 and 2 where fine-tuning holds 0 and
  # 1, so it is not paired: 6, 6 against 5, 6 is Welch's 0.5 +- 12.7 * 0.5 on 1 dof.
  rows = figures.differences([curve("hlp", 0, 0.0), curve("hlp", 1, 1.0),
                              curve("finetune", 0, 5.0), curve("finetune", 1, 6.0),
                              curve("scratch", 0, 5.5), curve("scratch", 1, 5.5),
                              curve("mixture", 1, 6.0), curve("mixture", 2, 6.0)])
  assert [(r["method"], r["baseline"], r["paired"]) for r in rows] == [
      ("hlp", "finetune", True), ("scratch", "finetune", True), ("mixture", "finetune", False)]
  assert [figures._verdict(r, "final_return") for r in rows] == ["behind", "level", "level"]
  assert (rows[0]["final_return_diff"], rows[0]["final_return_diff_ci_low"]) == (-5.0, -5.0)
  assert [r["final_return_p_above"] for r in rows] == [0.0, 0.5, 0.75]
  t1 = 12.706204736174707
  assert (rows[2]["final_return_diff_ci_low"], rows[2]["final_return_diff_ci_high"]) == (
      pytest.approx(0.5 - t1 * 0.5), pytest.approx(0.5 + t1 * 0.5))


def test_baseline_option_compares_with_another_method_and_a_wrong_name_is_one_line(tmp_path,
                                                                                  capsys):
  present = {"hlp", "hlp-anchor0.4", "finetune"}
  assert figures.baseline_of("hlp-lora", present, "hlp") == "hlp"
  assert figures.baseline_of("hlp-lora-anchor0.4", present, "hlp") == "hlp-anchor0.4"
  assert figures.baseline_of("finetune", present, "hlp") == "hlp"
  assert figures.baseline_of("hlp", present, "hlp") is None
  assert figures.baseline_of("hlp-anchor0.4", present, "hlp") is None
  run = str(tmp_path / "tr")
  write_run(run, "transfer", [row(m, "+x", s, t, r)
                              for m, base in (("hlp", 0.0), ("hlp-lora", 9.0))
                              for s in range(2) for t, r in ((0, 0.0), (1000, base + s))])
  out = tmp_path / "out"
  from hyperjax import cli
  assert cli.main(["figures", "--runs", run, "--out", str(out), "--baseline", "hlp"]) == 0
  md = (out / "results.md").read_text()
  # Finals 9, 10 against 0, 1 for the same seeds: each seed's difference is 9, and its AUC's (a
  # line from 0 to the final) 4.5.
  assert "## Differences from hlp" in md
  assert ("| +x | hlp-lora | hlp | 2 paired | +9.0 [+9.0, +9.0] | 1.00 | +4.5 [+4.5, +4.5] | "
          "ahead / ahead |") in md
  capsys.readouterr()
  for main, prefix in ((cli.main, ["figures"]), (figures.main, [])):
    bad = tmp_path / "bad"
    assert main([*prefix, "--runs", run, "--out", str(bad), "--baseline", "hpl"]) == 2
    err = capsys.readouterr().err
    assert err.endswith("--baseline 'hpl' names no transfer method of the runs (hlp, hlp-lora)\n")
    assert err.count("\n") == 1 and not bad.exists()


def test_single_seed_table_prints_na(tmp_path):
  run = tmp_path / "pretrain-one"
  write_run(str(run), "pretrain", [row("pretrain", "any", 0, t, r)
                                   for t, r in zip(STEPS, (0.0, 1000.0, 2000.0))])
  written = figures.make_figures([str(run)], str(tmp_path / "out"))
  assert [os.path.basename(p) for p in written] == ["figure2_pretrain.png", "results.md",
                                                    "results.csv"]
  assert "2000.0 [n/a]" in (tmp_path / "out" / "results.md").read_text()


def transfer_run(path, method, seeds, final, zeroshot=False):
  """A transfer run whose seed s of ``method`` ends at ``final + s`` on +x (from 0 at step 0)."""
  rows = [row(method, "+x", s, t, r) for s in seeds for t, r in ((0, 0.0), (STEPS[-1], final + s))]
  if zeroshot:
    rows += [row("zeroshot", "+x", s, t, 300.0) for s in seeds for t in (0, STEPS[-1])]
  write_run(str(path), "transfer", rows)
  return str(path)


def test_runs_holding_the_same_seeds_are_kept_apart(tmp_path, capsys):
  # Two experiments in directories of one name (a/tr, b/tr), each with seeds 0-2 of hlp: pooled,
  # they would make one line of "6 seeds" with a mean neither has.
  a = transfer_run(tmp_path / "a" / "tr", "hlp", range(3), 1000.0, zeroshot=True)
  b = transfer_run(tmp_path / "b" / "tr", "hlp", range(3), 5000.0)
  out = tmp_path / "out"
  figures.make_figures([a, b], str(out))
  assert capsys.readouterr().out.count("a/tr, b/tr hold the same seeds of a method") == 1
  results = read_results(out / "results.csv")
  assert set(results) == {("transfer", m, "+x") for m in ("a/tr: hlp", "b/tr: hlp", "zeroshot")}
  for name, final in (("a/tr: hlp", 1001.0), ("b/tr: hlp", 5001.0)):   # mean of final + 0, 1, 2
    cell = results[("transfer", name, "+x")]
    assert cell["seeds"] == "3" and float(cell["final_return_mean"]) == pytest.approx(final)
  # The zeroshot rows are a's only: they clash with no other run's, so they keep their name.
  assert results[("transfer", "zeroshot", "+x")]["runs"] == "tr"
  assert figures._is_zeroshot("a/tr: zeroshot") and not figures._is_zeroshot("a/tr: hlp")
  md = (out / "results.md").read_text()
  assert md.index("| a/tr: hlp |") < md.index("| b/tr: hlp |") < md.index("| zeroshot |")
  check_png(out / "figure3_transfer.png")


def test_runs_of_other_seeds_pool(tmp_path, capsys):
  # Seeds 0-2 in one run and 3-4 in another are one experiment run twice: one line of 5 seeds.
  a = transfer_run(tmp_path / "tr-1", "hlp", range(3), 1000.0)
  b = transfer_run(tmp_path / "tr-2", "hlp", range(3, 5), 1000.0)
  figures.make_figures([a, b], str(tmp_path / "out"))
  assert "hold the same seeds" not in capsys.readouterr().out
  cell = read_results(tmp_path / "out" / "results.csv")[("transfer", "hlp", "+x")]
  assert cell["seeds"] == "5" and float(cell["final_return_mean"]) == pytest.approx(1002.0)
  assert cell["runs"] == "tr-1;tr-2"


def test_short_names_tell_runs_apart():
  assert figures._short_names(["runs/tr-1", "runs/tr-2"]) == ["tr-1", "tr-2"]
  assert figures._short_names(["x/a/runs/tr", "y/a/runs/tr"]) == ["x/a/runs/tr", "y/a/runs/tr"]
  assert figures._split_label("x/tr: hlp-anchor0.4") == ("x/tr", "hlp-anchor0.4")
  assert figures._split_label("hlp") == ("", "hlp")


def test_archives_of_runs_give_the_figures_and_table_of_their_folders(runs_root, tmp_path):
  """`--runs A.tgz B.tar` (the GPU sessions' committed raw files): the same results.md and
  figures as the unpacked folders give; an archive of no run is a one-line error."""
  import tarfile
  with tarfile.open(tmp_path / "pre.tgz", "w:gz") as tar:
    tar.add(runs_root / "pretrain-a", arcname="runs/pretrain-a")
  with tarfile.open(tmp_path / "tr.tar", "w") as tar:
    tar.add(runs_root / "transfer-a", arcname="runs/transfer-a")
  folders = figures.make_figures([str(runs_root / "pretrain-a"), str(runs_root / "transfer-a")],
                                 str(tmp_path / "from-folders"))
  packed = figures.make_figures([str(tmp_path / "pre.tgz"), str(tmp_path / "tr.tar")],
                                str(tmp_path / "from-archives"))
  for a, b in zip(folders, packed):
    assert os.path.basename(a) == os.path.basename(b)
    with open(a, "rb") as fa, open(b, "rb") as fb:
      assert fa.read() == fb.read(), os.path.basename(a)
  with tarfile.open(tmp_path / "none.tgz", "w:gz") as tar:
    tar.add(runs_root / "transfer-a" / "config.json", arcname="notes/config.json")
  with pytest.raises(ValueError, match=r"^--runs .*none.tgz holds no run directory "
                     r"\(config.json \+ metrics.csv\)$"):
    figures.make_figures([str(tmp_path / "none.tgz")], str(tmp_path / "none"))
  assert not (tmp_path / "none").exists()


def test_archives_holding_the_same_folder_name_pool_as_the_folders_renamed_apart(tmp_path):
  """Two GPU calls' tarballs each hold `runs/tr-goal` (one method each, as the forty-eighth
  session's): given as archives, they give the results, differences and figures of the two
  folders unpacked and renamed apart, the methods compared paired by seed."""
  import tarfile
  runs = {}
  for method, returns in (("hlp", hlp_returns), ("finetune", finetune_returns)):
    runs[method] = tmp_path / method / "tr-goal"
    write_run(str(runs[method]), "transfer",
              [row(method, "-x", s, t, r) for s in range(3)
               for t, r in zip(STEPS, returns("-x", s))])
    with tarfile.open(tmp_path / f"{method}.tgz", "w:gz") as tar:
      tar.add(runs[method], arcname="runs/tr-goal")
  folders = figures.make_figures([str(runs["hlp"]), str(runs["finetune"])],
                                 str(tmp_path / "from-folders"))
  packed = figures.make_figures([str(tmp_path / "hlp.tgz"), str(tmp_path / "finetune.tgz")],
                                str(tmp_path / "from-archives"))
  for a, b in zip(folders, packed):
    with open(a, "rb") as fa, open(b, "rb") as fb:
      assert fa.read() == fb.read(), os.path.basename(a)
  with open(tmp_path / "from-archives" / "differences.csv") as f:
    (diff,) = list(csv.DictReader(f))
  # hlp -x seeds end at 2010, 2110, 2210; finetune at 1200, 1250, 1300: +860, paired by seed
  assert (diff["direction"], diff["method"], diff["paired"]) == ("-x", "hlp", "True")
  assert float(diff["final_return_diff"]) == pytest.approx(2110.0 - 1250.0)


def test_legend_counts_seeds_in_the_singular_and_the_plural():
  """Figure 3's legend: seeds per direction, one count or a range where directions differ."""
  assert figures._n_label([1, 1]) == "n=1 seed"
  assert figures._n_label([5, 5, 5, 5]) == "n=5 seeds"
  assert figures._n_label([3, 5]) == "n=3\u20135 seeds"
  assert figures._n_label([1, 2]) == "n=1\u20132 seeds"


def test_no_runs_raises(tmp_path, capsys):
  empty = tmp_path / "runs"
  empty.mkdir()
  with pytest.raises(ValueError, match="no runs found under .*make pretrain"):
    figures.make_figures(None, str(tmp_path / "out"), root=str(empty))
  assert figures.main(["--root", str(empty)]) == 2
  assert "no runs found" in capsys.readouterr().err


def test_ci_coverage_script_shows_the_bootstrap_too_narrow_for_five_seeds(capsys):
  """experiments/ci_coverage.py, why the results table's intervals are Student's t: for 5 normal
  seeds the percentile bootstrap holds the true mean well under 95% of the time, t's near it."""
  import importlib.util
  path = os.path.join(os.path.dirname(__file__), os.pardir, "experiments", "ci_coverage.py")
  spec = importlib.util.spec_from_file_location("ci_coverage", path)
  script = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(script)
  boot, t = script.coverage(5, 400)
  assert boot < 0.9 and 0.92 < t < 0.98, (boot, t)
  for bad in (["--seeds", "1"], ["--seeds", "five"], ["--samples", "0"]):
    with pytest.raises(SystemExit) as e:
      script.main(bad)
    assert e.value.code == 2
    assert capsys.readouterr().err.strip().splitlines()[-1].startswith("ci_coverage.py: error: ")


def test_transfer_panels_span_the_steps_when_the_first_panel_holds_only_zeroshot(tmp_path,
                                                                                    monkeypatch):
  """A run of -x only beside a zero-shot run of all directions (the forty-eighth GPU session's
  figure): every panel's x-axis reaches the last env step, not the 0-1 that the +x panel's
  zero-shot line alone (an axhline, no x data) gave the shared axis."""
  import matplotlib.pyplot as plt
  write_run(str(tmp_path / "tr"), "transfer",
            [row("hlp", "-x", s, t, r) for s in range(2) for t, r in zip(STEPS, (0.0, 1e3, 2e3))])
  write_run(str(tmp_path / "zs"), "transfer",
            [row("zeroshot", d, 0, 0, 300.0) for d in ("+x", "-x")])
  kept = []
  monkeypatch.setattr(plt, "close", kept.append)
  figures.figure_transfer([str(tmp_path / "tr"), str(tmp_path / "zs")], str(tmp_path / "f.png"))
  (fig,) = kept
  panels = [ax for ax in fig.axes if ax.get_visible() and ax.get_title()]
  assert [ax.get_title() for ax in panels] == ["direction +x", "direction -x"]
  for ax in panels:
    left, right = ax.get_xlim()
    assert left == 0 and right >= STEPS[-1], (ax.get_title(), left, right)
