"""``hyperjax render``: a GIF with one frame per state and a trajectory PNG from a point-mass
pretrain run (CLI in-process), the right (direction, seed) of a transfer run, an HLP at its
identity start replaying its LLP's episode, episodes cut at termination, and the MJX Ant drawn
offscreen by MuJoCo (OSMesa on a CPU)."""

import os

import imageio.v3 as iio
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hyperjax import checkpoint, render, runio
from hyperjax.cli import main
from hyperjax.commands import run_groups
from hyperjax.config import make_config
from hyperjax.ddpg import Policy, make_actor_policy
from hyperjax.envs import make_env
from hyperjax.envs.point import PointMass
from hyperjax.envs.wrappers import EpisodeAutoReset
from hyperjax.transfer import make_policy

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

pytestmark = pytest.mark.filterwarnings("ignore:Brax System:UserWarning")


@pytest.fixture(scope="module")
def pretrain_run(tmp_path_factory):
  """A smoke pretrain of the point mass (one seed, one chunk), run by the CLI in this process."""
  run = tmp_path_factory.mktemp("render") / "pretrain"
  assert main(["pretrain", "--preset", "smoke", "--env", "point", "--steps", "6400", "--out",
               str(run), "--quiet"]) == 0
  return run


def _fake_transfer_run(path, llp_run, method, dirs, seeds, anchors=None, **overrides):
  """A transfer run directory as ``commands.transfer`` writes it, with untrained params: element
  b of the (anchor weight, direction, seed) batch is initialised from PRNGKey(b), so each is
  told apart, and saved under its label (``anchors``: a weight list, one label per weight)."""
  llp_cfg, frozen_all = checkpoint.load_llp(str(llp_run))
  if anchors:
    overrides["actor_anchor"] = max(anchors)
  cfg = make_config("smoke", env="point", method=method, direction=dirs[0], **overrides)
  policy = make_policy(cfg, llp_cfg, 4, 2)
  frozen = jax.tree.map(lambda x: x[0], frozen_all)
  groups = run_groups(cfg, anchors)
  params = [policy.init(jax.random.PRNGKey(b), frozen)
            for b in range(len(groups) * len(dirs) * len(seeds))]
  os.makedirs(path)
  runio.write_config(str(path), "transfer", cfg, preset="smoke", seeds=seeds, directions=dirs,
                     methods=[method], llp=os.path.abspath(llp_run),
                     configs={method: cfg.to_dict()}, anchors=anchors)
  n = len(dirs) * len(seeds)
  for g, (label, _) in enumerate(groups):
    checkpoint.save_tree(str(path / label),
                         jax.tree.map(lambda *xs: jnp.stack(xs), *params[g * n:(g + 1) * n]))
  return params


def test_render_writes_a_gif_of_every_state_and_a_trajectory_png(pretrain_run, capsys):
  assert main(["render", "--run", str(pretrain_run), "--dir", "+x", "--steps", "20"]) == 0
  gif = pretrain_run / "episode-pretrain_+x_seed0.gif"
  png = pretrain_run / "trajectory-pretrain_+x_seed0.png"
  assert capsys.readouterr().out.split() == [str(gif), str(png)]
  frames = iio.imread(gif, index=None)
  assert frames.shape[0] == 21   # the reset state and 20 steps (the arena is far away)
  assert frames.shape[-1] == 3 and frames.std() > 10
  assert all(np.any(a != b) for a, b in zip(frames[:-1], frames[1:]))
  assert png.read_bytes()[:8] == PNG_MAGIC


def test_an_archived_pretrain_run_renders_into_out_as_its_folder_does(pretrain_run, tmp_path,
                                                                      capsys):
  """`--run RUN.tgz` (as the committed docs/*/pre.tgz): the same episode as the folder gives,
  written to --out; without --out, or with an archive holding no pretrain run, a one-line
  error."""
  import tarfile
  archive = tmp_path / "pre.tgz"
  with tarfile.open(archive, "w:gz") as tar:
    tar.add(pretrain_run, arcname="runs/pre")
  args = ["render", "--dir", "+y", "--steps", "12"]
  assert main([*args, "--run", str(pretrain_run), "--out", str(tmp_path / "folder")]) == 0
  assert main([*args, "--run", str(archive), "--out", str(tmp_path / "packed")]) == 0
  err = capsys.readouterr().err
  assert err.count("[render] pretrain, direction +y, seed 0: return ") == 2
  first, second = [line for line in err.splitlines() if "return" in line]
  assert first == second
  name = "episode-pretrain_+y_seed0.gif"
  assert np.array_equal(iio.imread(tmp_path / "folder" / name, index=None),
                        iio.imread(tmp_path / "packed" / name, index=None))
  assert main([*args, "--run", str(archive)]) == 2
  assert capsys.readouterr().err == (f"hyperjax: error: --run {archive} is an archive: pass "
                                     "--out, the folder for the video\n")
  empty = tmp_path / "empty.tar"
  with tarfile.open(empty, "w") as tar:
    tar.add(pretrain_run / "config.json", arcname="config.json")
  assert main([*args, "--run", str(empty), "--out", str(tmp_path / "none")]) == 2
  assert "holds no pretrain run" in capsys.readouterr().err
  assert not (tmp_path / "none").exists() and not any(
      tmp_path.joinpath(d).exists() for d in ("runs", "pre"))


def test_frame_every_keeps_every_kth_state_and_the_last_at_real_speed(pretrain_run, tmp_path,
                                                                       capsys):
  out = tmp_path / "small"
  assert main(["render", "--run", str(pretrain_run), "--dir", "+x", "--steps", "20",
               "--frame-every", "6", "--out", str(out)]) == 0
  assert main(["render", "--run", str(pretrain_run), "--dir", "+x", "--steps", "20",
               "--out", str(tmp_path / "full")]) == 0
  gif = out / "episode-pretrain_+x_seed0.gif"
  full = iio.imread(tmp_path / "full" / "episode-pretrain_+x_seed0.gif", index=None)
  frames = iio.imread(gif, index=None)
  assert frames.shape[0] == 5   # states 0, 6, 12, 18 and the last, 20
  assert iio.immeta(gif, index=0)["duration"] == pytest.approx(600)   # 6 states of dt 0.1 s
  # The same drawings as the full video's states 0, 6, 12, 18, 20 (the progress bar along the
  # bottom edge aside; GIF palettes differ by a few levels), not as its neighbours'.
  diff = lambda idx: np.abs(frames[:, :-3].astype(int) - full[idx, :-3].astype(int)).mean()
  right, shifted = diff([0, 6, 12, 18, 20]), diff([1, 7, 13, 19, 19])
  assert right < 0.1 and 10 * right < shifted, (right, shifted)
  np.testing.assert_array_equal(render.frame_indices(21, 6), [0, 6, 12, 18, 20])
  np.testing.assert_array_equal(render.frame_indices(19, 6), [0, 6, 12, 18])
  assert render.video_size(None, False) == render.GIF_SIZE
  assert render.video_size(250, True) == (176, 240)   # 4:3, multiples of 16 for H.264
  capsys.readouterr()
  for bad in (["--frame-every", "0"], ["--width", "10"]):
    assert main(["render", "--run", str(pretrain_run), "--out", str(tmp_path / "no"), *bad]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hyperjax: error: ") and err.count("\n") == 1, err
  assert not (tmp_path / "no").exists()


def test_rollout_is_the_policy_stepped_through_the_env(pretrain_run):
  spec = render.load_run_policy(str(pretrain_run), direction="-y")
  assert (spec.method, spec.direction, spec.seed, spec.note) == ("pretrain", "-y", 0, None)
  episode = render.rollout(spec.cfg, spec.env, spec.policy, spec.params, spec.frozen,
                           spec.obs_stats, 5, "-y", jax.random.PRNGKey(0))
  state = spec.env.reset(jax.random.PRNGKey(0), jnp.array([0.0, 0.0, -1.0]))
  xy, rewards = [state.pipeline_state[:2]], []
  for _ in range(5):
    state = spec.env.step(state, spec.policy.apply(spec.params, {}, state.obs, spec.obs_stats))
    xy.append(state.pipeline_state[:2])
    rewards.append(state.reward)
  np.testing.assert_allclose(episode.xy, np.stack(xy), rtol=1e-5, atol=1e-6)
  np.testing.assert_allclose(episode.rewards, np.stack(rewards), rtol=1e-5, atol=1e-6)
  assert episode.length == 5 and not episode.terminated and episode.dt == pytest.approx(0.1)


def test_rollout_stops_at_termination():
  env = EpisodeAutoReset(PointMass(arena=0.3, reset_noise_scale=0.0), 100)
  push_x = Policy(None, lambda params, frozen, obs, stats: jnp.array([1.0, 0.0]), None)
  episode = render.rollout(make_config("smoke", env="point"), env, push_x, {}, {}, None, 50, "+x",
                           jax.random.PRNGKey(0))
  # v' = v + 0.1 (4 - v) = 0.4, 0.76, 1.084, 1.3756; p' = p + 0.1 v' leaves |p| <= 0.3 at step 4.
  assert episode.terminated and episode.length == 4 and episode.qpos.shape == (5, 2)
  np.testing.assert_allclose(episode.xy[:, 0], [0.0, 0.04, 0.116, 0.2244, 0.36196], rtol=1e-5)
  np.testing.assert_allclose(episode.rewards, [0.3, 0.66, 0.984, 1.2756], rtol=1e-5)  # v - 0.1


def test_transfer_run_renders_the_chosen_direction_and_seed(pretrain_run, tmp_path, capsys):
  run = tmp_path / "scratch"
  params = _fake_transfer_run(run, pretrain_run, "scratch", ["+x", "-y"], [0, 1])
  spec = render.load_run_policy(str(run), direction="-y", seed_index=1)
  assert (spec.method, spec.direction, spec.seed) == ("scratch", "-y", 1)
  expected = params[1 * 2 + 1]   # batch order: (d, s) for d in directions for s in seeds
  jax.tree.map(np.testing.assert_array_equal, spec.params, expected)
  assert "no observation statistics" in spec.note
  for bad in (["--dir", "+y"], ["--seed-index", "2"], ["--method", "hlp"]):
    assert main(["render", "--run", str(run), *bad]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hyperjax: error: ") and err.count("\n") == 1, err
  assert main(["render", "--run", str(tmp_path / "missing")]) == 2


def test_hlp_at_its_identity_start_replays_its_llp(pretrain_run, tmp_path, capsys):
  run = tmp_path / "hlp"
  _fake_transfer_run(run, pretrain_run, "hlp", ["-y"], [0])
  out = tmp_path / "out"
  assert main(["render", "--run", str(run), "--steps", "10", "--out", str(out)]) == 0
  assert sorted(os.listdir(out)) == ["episode-hlp_-y_seed0.gif", "trajectory-hlp_-y_seed0.png"]
  assert "no observation statistics" in capsys.readouterr().err
  episodes = []
  for run_dir in (run, pretrain_run):
    spec = render.load_run_policy(str(run_dir), direction="-y")
    episodes.append(render.rollout(spec.cfg, spec.env, spec.policy, spec.params, spec.frozen,
                                   spec.obs_stats, 10, "-y", jax.random.PRNGKey(spec.seed)))
  hlp, llp = episodes
  np.testing.assert_array_equal(hlp.qpos, llp.qpos)
  assert hlp.ret == llp.ret and np.ptp(llp.xy, axis=0).max() > 0


def test_method_takes_a_label_or_a_method_with_one(pretrain_run, tmp_path, capsys):
  """Params lie under the method's label: a variant's (hlp-film) is found by its method's name;
  of a weight list's runs (hlp-anchor0.5, hlp-anchor2), each by its label, the method's name
  alone being ambiguous."""
  film = tmp_path / "film"
  params = _fake_transfer_run(film, pretrain_run, "hlp", ["-y"], [0], modulation="film")
  for method in (None, "hlp", "hlp-film"):
    spec = render.load_run_policy(str(film), method=method)
    assert spec.method == "hlp-film"
    jax.tree.map(np.testing.assert_array_equal, spec.params, params[0])
  run = tmp_path / "anchors"
  params = _fake_transfer_run(run, pretrain_run, "hlp", ["+x", "-y"], [0], anchors=[0.5, 2.0])
  spec = render.load_run_policy(str(run), method="hlp-anchor2", direction="-y")
  assert (spec.method, spec.cfg.actor_anchor) == ("hlp-anchor2", 2.0)
  jax.tree.map(np.testing.assert_array_equal, spec.params, params[1 * 2 + 1])
  assert render.load_run_policy(str(run)).method == "hlp-anchor0.5"   # the first label
  assert main(["render", "--run", str(run), "--method", "hlp"]) == 2
  assert capsys.readouterr().err == (f"hyperjax: error: {run} trained hlp at several anchor "
                                     f"weights: pass --method hlp-anchor0.5 or hlp-anchor2\n")
  assert main(["render", "--run", str(run), "--method", "hlp-anchor1"]) == 2
  assert "it ran hlp-anchor0.5, hlp-anchor2" in capsys.readouterr().err


def test_runs_moved_together_still_find_their_llp(pretrain_run, tmp_path, capsys):
  """A transfer run records its LLP's absolute path; copied elsewhere beside that LLP (runs
  brought back from a GPU machine), it finds the LLP by name there, and says where it looked
  when the LLP is gone."""
  import shutil
  home = tmp_path / "home"
  _fake_transfer_run(home / "hlp", pretrain_run, "hlp", ["-y"], [0])
  shutil.copytree(pretrain_run, home / "pretrain")
  moved = tmp_path / "moved"
  shutil.copytree(home, moved)
  shutil.rmtree(home)
  recorded = runio.read_config(str(moved / "hlp"))["llp"]
  assert recorded == str(pretrain_run)
  shutil.move(str(pretrain_run), str(tmp_path / "away"))   # the recorded path is gone too
  try:
    spec = render.load_run_policy(str(moved / "hlp"))
    llp_cfg, frozen = checkpoint.load_llp(str(moved / "pretrain"))
    jax.tree.map(np.testing.assert_array_equal, spec.frozen, jax.tree.map(lambda x: x[0], frozen))
    shutil.rmtree(moved / "pretrain")
    assert main(["render", "--run", str(moved / "hlp"), "--steps", "2"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is gone" in err and str(moved / "pretrain") in err, err
  finally:
    shutil.move(str(tmp_path / "away"), str(pretrain_run))


def test_ant_is_rendered_offscreen_from_mjx_states():
  try:
    render.make_renderer(16, 16).close()
  except ValueError as e:
    pytest.skip(str(e))
  env = make_env("ant", None, 100)
  policy = make_actor_policy(env.observation_size, env.action_size, (16,), False)
  params = policy.init(jax.random.PRNGKey(1), {})
  episode = render.rollout(make_config("smoke", env="ant", obs_norm=False), env, policy, params,
                           {}, None, 4, None, jax.random.PRNGKey(0))
  assert episode.qpos.shape == (5, 15) and not episode.terminated
  assert np.abs(episode.qpos[-1] - episode.qpos[0]).max() > 1e-3   # the Ant moved
  frames = render.render_frames(episode.qpos, 48, 64)
  assert frames.shape == (5, 48, 64, 3) and frames.dtype == np.uint8
  assert all(f.reshape(-1, 3).std(0).max() > 10 for f in frames)   # not one colour
  assert all(np.any(a[:-3] != b[:-3]) for a, b in zip(frames[:-1], frames[1:]))  # bar aside
  with pytest.raises(ValueError, match="15 coordinates"):
    render.render_frames(episode.qpos[:, :7], 48, 64)


# hyperjax evaluate -------------------------------------------------------------------------------

def test_evaluate_from_the_runs_own_states_gives_its_final_evaluation(pretrain_run, tmp_path,
                                                                      capsys):
  import csv
  import json
  out = tmp_path / "scores.json"
  assert main(["evaluate", "--run", str(pretrain_run), "--run-states", "--json", str(out)]) == 0
  final = list(csv.DictReader(open(pretrain_run / "metrics.csv")))[-1]
  (scored,) = json.load(open(out))["policies"]
  assert (scored["method"], scored["direction"], scored["seed"]) == ("pretrain", "any", 0)
  assert scored["episodes"] == len(scored["episode_returns"]) == 10
  for ours, theirs in (("mean_return", "eval_return"), ("stderr", "eval_return_stderr"),
                       ("speed", "eval_speed"), ("mean_length", "eval_length")):
    assert scored[ours] == pytest.approx(float(final[theirs]), rel=1e-4), ours
  line = capsys.readouterr().out
  assert line.startswith("pretrain, direction any, seed 0: return ") and "over 10 episodes" in line


def test_final_eval_envs_scores_the_episodes_evaluate_plays(tmp_path, capsys):
  """``--final-eval-envs 24``: the run's final evaluation (and a target check's, the same
  program) plays the 24 episodes ``hyperjax evaluate --episodes 24`` plays, not the rows' 10
  eval envs from their own first states; the rows keep theirs. ``--run-states`` replays it."""
  import csv
  import json
  run, out = tmp_path / "pretrain", tmp_path / "scores.json"
  assert main(["pretrain", "--preset", "smoke", "--env", "point", "--steps", "6400",
               "--final-eval-envs", "24", "--out", str(run)]) == 0
  assert ", the final evaluation and target checks over 24 episodes" in capsys.readouterr().out
  rows = list(csv.DictReader(open(run / "metrics.csv")))
  assert main(["evaluate", "--run", str(run), "--episodes", "24", "--json", str(out)]) == 0
  (scored,) = json.load(open(out))["policies"]
  for ours, theirs in (("mean_return", "eval_return"), ("stderr", "eval_return_stderr"),
                       ("speed", "eval_speed"), ("mean_length", "eval_length")):
    assert scored[ours] == pytest.approx(float(rows[-1][theirs]), rel=1e-4), ours
  # --run-states replays the final evaluation: here its 24 episodes, not the rows' 10
  assert main(["evaluate", "--run", str(run), "--run-states", "--json", str(out)]) == 0
  (own,) = json.load(open(out))["policies"]
  assert own["episodes"] == 24 and own["episode_returns"] == scored["episode_returns"]
  assert json.load(open(run / "config.json"))["config"]["final_eval_envs"] == 24


def test_evaluate_episodes_are_the_render_rollouts_of_their_keys(pretrain_run, tmp_path):
  import json
  from hyperjax.evaluate import episode_keys
  out = tmp_path / "scores.json"
  for precision in ("default", "highest"):
    assert main(["evaluate", "--run", str(pretrain_run), "--dir", "-y", "--episodes", "3",
                 "--steps", "20", "--episode-seed", "5", "--precision", precision,
                 "--json", str(out)]) == 0
    (scored,) = json.load(open(out))["policies"]
    spec = render.load_run_policy(str(pretrain_run), direction="-y")
    episodes = [render.rollout(spec.cfg, spec.env, spec.policy, spec.params, spec.frozen,
                               spec.obs_stats, 20, "-y", key) for key in episode_keys(5, 3)]
    np.testing.assert_allclose(scored["episode_returns"], [e.ret for e in episodes], rtol=1e-5)
    assert scored["episode_lengths"] == [e.length for e in episodes]
    assert len(set(scored["episode_returns"])) == 3   # three initial states, three returns
  assert main(["evaluate", "--run", str(pretrain_run), "--dir", "-y", "--episodes", "5",
               "--steps", "20", "--episode-seed", "5", "--json", str(out)]) == 0
  (more,) = json.load(open(out))["policies"]   # more episodes add to fewer (episode_keys)
  np.testing.assert_allclose(more["episode_returns"][:3], scored["episode_returns"], rtol=1e-5)


def test_evaluate_counts_rewards_until_termination():
  from hyperjax.evaluate import Scores, make_scores
  env = EpisodeAutoReset(PointMass(arena=0.3, reset_noise_scale=0.0), 100)
  push_x = Policy(None, lambda params, frozen, obs, stats: jnp.array([1.0, 0.0]), None)
  scores_fn = make_scores(env, push_x, 50)
  scores = Scores(*(np.asarray(x) for x in scores_fn(
      {}, {}, None, jnp.array([0.0, 1.0, 0.0]), jax.random.split(jax.random.PRNGKey(0), 2))))
  # v = 0.4, 0.76, 1.084, 1.3756 along +x (test_rollout_stops_at_termination); p leaves at step 4
  np.testing.assert_allclose(scores.ret, [3.2196, 3.2196], rtol=1e-5)   # sum of v - 0.1
  np.testing.assert_array_equal(scores.length, [4, 4])
  np.testing.assert_allclose(scores.speed, [0.9049] * 2, rtol=1e-5)
  np.testing.assert_allclose(scores.task_velocity, [0.9049] * 2, rtol=1e-5)
  s = scores.summary(50)
  assert (s["episodes"], s["ended_early"], s["stderr"]) == (2, 2, 0.0)


def test_evaluate_scores_every_seed_of_a_transfer_run(pretrain_run, tmp_path, capsys):
  run = tmp_path / "scratch"
  _fake_transfer_run(run, pretrain_run, "scratch", ["+x"], [0, 1])
  assert main(["evaluate", "--run", str(run), "--seed-index", "all", "--episodes", "4",
               "--steps", "10"]) == 0
  lines = capsys.readouterr().out.splitlines()
  assert [line.split(":")[0] for line in lines] == ["scratch, direction +x, seed 0",
                                                    "scratch, direction +x, seed 1"]
  assert lines[0].split(":")[1] != lines[1].split(":")[1]   # two params, two scores


@pytest.mark.parametrize("bad, message", [
    (["--episodes", "0"], "--episodes must be between 1 and 65536, got 0"),
    (["--seed-index", "first"], "--seed-index must be an integer or all, got 'first'"),
    (["--seed-index", "3"], "--seed-index 3 is out of range"),
    (["--precision", "low"], "--precision must be one of default, highest, got 'low'"),
    (["--run-states", "--episodes", "8"],
     "--run-states scores the run's final evaluation's episodes"),
    (["--run-states", "--dir", "+x"], "--run-states applies to a pretrain run's own task"),
    (["--json", "{tmp}/no/such/folder/s.json"], "its folder"),
    (["--steps", "-1"], "--steps must be positive, got -1"),
])
def test_evaluate_rejects_bad_input_in_one_line(pretrain_run, tmp_path, capsys, bad, message):
  args = [a.replace("{tmp}", str(tmp_path)) for a in bad]
  assert main(["evaluate", "--run", str(pretrain_run), *args]) == 2
  captured = capsys.readouterr()
  assert captured.err.startswith("hyperjax: error: ") and captured.err.count("\n") == 1
  assert message in captured.err and captured.out == ""
  assert os.listdir(tmp_path) == []
  assert main(["evaluate", "--run", ""]) == 2
  assert "--run is empty" in capsys.readouterr().err


def test_evaluate_runs_alike_but_for_their_seed_share_one_program(pretrain_run, tmp_path,
                                                                  monkeypatch, capsys):
  import shutil
  from hyperjax import evaluate
  built = []
  make_scores = evaluate.make_scores
  monkeypatch.setattr(evaluate, "make_scores",
                      lambda *a, **k: built.append(a) or make_scores(*a, **k))
  again = tmp_path / "again"
  shutil.copytree(pretrain_run, again)
  scratch = tmp_path / "scratch"
  _fake_transfer_run(scratch, pretrain_run, "scratch", ["+x"], [0])
  assert main(["evaluate", "--run", str(pretrain_run), str(again), str(scratch), "--episodes",
               "2", "--steps", "5"]) == 0
  assert len(built) == 2   # the pretrain run's program twice, the transfer run's once
  lines = capsys.readouterr().out.splitlines()
  assert [line.split(": ")[0] for line in lines] == [str(pretrain_run), str(again), str(scratch)]
  assert lines[0].split(": ", 1)[1] == lines[1].split(": ", 1)[1]   # one policy, one score
