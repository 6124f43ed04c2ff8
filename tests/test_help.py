"""`--help` lists every config field with its own doc text and default (one source of truth)."""

import dataclasses

import pytest

from hyperjax import cli
from hyperjax.config import Config


@pytest.mark.parametrize("command, skip", [("pretrain", {"steps", "method"}),
                                           ("transfer", {"steps", "method", "direction",
                                                         "actor_anchor"})])
def test_every_config_field_is_in_help(command, skip, capsys):
  with pytest.raises(SystemExit) as e:
    cli.main([command, "--help"])
  assert e.value.code == 0
  text = " ".join(capsys.readouterr().out.split())   # undo argparse's line wrapping
  for field in dataclasses.fields(Config):
    if field.name in skip:
      continue
    assert "--" + field.name.replace("_", "-") in text, field.name
    doc = " ".join(field.metadata["doc"].split())
    assert doc[:40] in text, field.name
  for option in ("--preset", "--seeds", "--steps", "--out", "--resume", "--ckpt-every"):
    assert option in text
  assert "(default: 1024)" in text   # num_envs' default is shown
  if command == "transfer":   # its own option: a list of weights, trained in one program
    assert "--actor-anchor W[,W...]" in text and "labelled METHOD-anchorW" in text


def test_importing_the_envs_prints_nothing():
  """MJX's "Failed to import warp" lines (printed on import without the optional MuJoCo Warp
  backend) are swallowed: `hyperjax --help` and every command start with a clean stdout."""
  import os
  import subprocess
  import sys
  repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
  proc = subprocess.run([sys.executable, "-c", "import hyperjax.envs, brax.envs"], cwd=repo,
                        env=dict(os.environ, PYTHONPATH=repo), capture_output=True, text=True,
                        timeout=300)
  assert proc.returncode == 0, proc.stderr
  assert proc.stdout == ""
