"""The presets: each one, and its transfer variant, is a valid config; `paper` is the paper's
budget and plain twin-critic DDPG; the traced hyperparameters are what vmap sweeps."""

import pytest

from hyperjax.config import (MAX_EVAL_GROUPS, PRESETS, TRACED_FIELDS, TRANSFER_OVERRIDES, Config,
                             make_config)


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_every_preset_and_its_transfer_variant_validates(preset):
  cfg = make_config(preset)
  assert cfg.total_steps >= cfg.steps            # steps are rounded up to whole chunks
  # a chunk holds one whole episode, or (`fast` since the sixteenth GPU session: quarter-episode
  # chunks) the eval episodes are staggered over a few chunks, each row still >= 10 episodes
  assert cfg.iters_per_chunk >= cfg.episode_length or 1 < cfg.eval_groups <= MAX_EVAL_GROUPS
  assert cfg.num_eval_envs >= 10
  tr = make_config(preset, method="finetune", direction="+x",
                   **TRANSFER_OVERRIDES.get(preset, {}))
  assert tr.total_steps >= tr.steps and tr.direction == "+x"


def test_paper_preset_is_the_papers_budget_and_plain_ddpg():
  cfg = make_config("paper")
  assert cfg.steps == 3_000_000 and cfg.n_step == 1
  assert not cfg.obs_norm and not cfg.layer_norm
  assert cfg.actor_hidden == (400, 300) and cfg.critic_hidden == (400, 300)
  assert make_config("paper", method="hlp", **TRANSFER_OVERRIDES["paper"]).steps == 1_000_000


def test_fast_preset_judges_a_target_by_256_episodes_and_its_transfer_by_the_rows():
  """`fast` pretraining: final evaluation and target checks over 256 episodes (a 16-episode row
  past 6,000 read high on the GPU), `--final-eval-envs 0` restoring the rows' rule; its transfer
  keeps the rows' 16 episodes, as every transfer run so far; the CPU presets, too."""
  assert make_config("fast").final_eval_envs == 256
  assert make_config("fast", final_eval_envs=0).final_eval_envs == 0
  tr = make_config("fast", method="hlp", direction="+x", **TRANSFER_OVERRIDES["fast"])
  assert tr.final_eval_envs == 0 and tr.num_eval_envs == 16
  assert [make_config(p).final_eval_envs for p in ("smoke", "cpu", "paper")] == [0, 0, 0]


def test_unknown_preset_and_option_are_one_line_errors():
  with pytest.raises(ValueError, match=r"^unknown preset 'fastest': expected one of smoke, cpu, paper, fast$"):
    make_config("fastest")
  with pytest.raises(ValueError, match=r"^unknown option\(s\): batch$"):
    make_config("smoke", batch=3)


def test_traced_fields_are_the_hparams_vmap_sweeps():
  assert set(TRACED_FIELDS) == {"actor_lr", "critic_lr", "gamma", "tau", "expl_noise",
                                "expl_noise_min", "target_noise", "target_noise_clip",
                                "reward_scale", "actor_anchor"}
  hp = make_config("smoke", gamma=0.95).hparams()
  assert float(hp.gamma) == pytest.approx(0.95)
  assert float(hp.expl_noise_min) == pytest.approx(float(hp.expl_noise))   # negative: same


def test_warmup_options_are_checked_with_one_line_errors():
  # smoke: 12,800 env steps, 3,200 of them the warm-up, so 9,600 for the critic warm-up and after.
  assert make_config("smoke", critic_warmup_steps=9_599).critic_warmup_updates == 600
  with pytest.raises(ValueError, match=r"^critic_warmup_steps=9600 leaves the actor no step to "
                                       r"learn in: the run has 9600 env steps after its warm-up$"):
    make_config("smoke", critic_warmup_steps=9_600)
  with pytest.raises(ValueError, match=r"^critic_warmup_steps must be >= 0, got -1$"):
    make_config("smoke", critic_warmup_steps=-1)
  with pytest.raises(ValueError, match=r"^unknown warmup_actions 'random': expected one of "
                                       r"uniform, policy$"):
    make_config("smoke", warmup_actions="random")


def test_actor_anchor_is_for_hlp_and_finetune_only():
  assert make_config("smoke", method="finetune", actor_anchor=2.5).actor_anchor == 2.5
  with pytest.raises(ValueError, match=r"^actor_anchor keeps the action near one frozen LLP's: "
                                       r"it applies to the methods hlp and finetune, not mixture$"):
    make_config("smoke", method="mixture", actor_anchor=1.0)
  # A transfer run's zeroshot config from before 2026-12-23 holds the anchor's weight: it loads.
  old = make_config("smoke", method="finetune", actor_anchor=0.4).to_dict()
  assert Config.from_dict(dict(old, method="zeroshot")).actor_anchor == 0.4
  with pytest.raises(ValueError, match=r"^actor_anchor must be a finite number >= 0, got -1.0$"):
    make_config("smoke", actor_anchor=-1.0)
  with pytest.raises(ValueError, match=r"^actor_anchor_decay_steps must be >= 0, got -1$"):
    make_config("smoke", actor_anchor_decay_steps=-1)
