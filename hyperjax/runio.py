"""Run directories: config.json, metrics.csv (appended atomically row-block by row-block),
TensorBoard event files."""

from __future__ import annotations

import csv
import datetime
import io
import json
import os
import platform

METRIC_COLUMNS = ("method", "direction", "seed", "env_steps", "eval_return", "eval_return_stderr",
                  "eval_speed", "eval_task_velocity", "eval_length", "critic_loss", "actor_loss",
                  "q", "train_reward", "wall_s")


def make_dirs(path: str, what: str = "output directory") -> None:
  """``os.makedirs(path, exist_ok=True)``, a failure (a file in the way, no permission, a
  read-only disk) raised as a ValueError that names ``what`` and ``path``: the CLI's one-line
  error instead of a traceback."""
  try:
    os.makedirs(path, exist_ok=True)
  except OSError as e:
    raise ValueError(f"cannot create {what} {path}: {e.strerror or e}") from None


def new_run_dir(kind: str, out: str | None, force: bool = False, root: str = "runs") -> str:
  """A fresh run directory: ``out`` if given (refused if it exists, unless ``force``), else
  ``runs/<kind>-<timestamp>[-n]``. Never overwrites an existing run."""
  if out:
    if os.path.exists(out) and not force:
      raise ValueError(f"output directory {out} already exists: pass --force to write into it, "
                       f"or choose another --out")
    if os.path.exists(out) and not os.path.isdir(out):
      raise ValueError(f"output directory {out} exists and is not a directory")
    if os.path.isdir(out):
      clear_run_outputs(out)
    make_dirs(out)
    return out
  stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
  base = os.path.join(root, f"{kind}-{stamp}")
  make_dirs(root, "the runs folder")
  path, n = base, 1
  while True:
    try:
      os.mkdir(path)
      return path
    except FileExistsError:
      n += 1
      path = f"{base}-{n}"
    except OSError as e:
      raise ValueError(f"cannot create run directory {path}: {e.strerror or e}") from None


RUN_FILES = ("config.json", "metrics.csv", "methods_done.json")
RUN_DIRS = ("tb", "ckpt", "llp")


def clear_run_outputs(run_dir: str) -> None:
  """Removes what an earlier run wrote into ``run_dir`` (``--force``), so that its metrics rows,
  TensorBoard events, checkpoints and params do not mix with the new run's; anything else in
  the folder is left alone."""
  import shutil
  from hyperjax.config import METHODS
  for name in os.listdir(run_dir):
    path, base = os.path.join(run_dir, name), name.removesuffix(".tmp")   # and half-written ones
    method_params = any(base == m or base.startswith(m + "-") for m in METHODS)
    if os.path.isdir(path) and (base in RUN_DIRS or method_params):
      shutil.rmtree(path)
    elif os.path.isfile(path) and base in RUN_FILES:
      os.remove(path)


def environment_info() -> dict:
  import jax
  devices = jax.devices()
  return dict(jax=jax.__version__, python=platform.python_version(),
              backend=jax.default_backend(), device=devices[0].device_kind,
              num_devices=len(devices), date=datetime.date.today().isoformat(),
              xla_flags=os.environ.get("XLA_FLAGS", ""))


def write_config(run_dir: str, kind: str, cfg, **extra) -> None:
  meta = dict(kind=kind, config=cfg.to_dict(), environment=environment_info(), **extra)
  tmp = os.path.join(run_dir, "config.json.tmp")
  with open(tmp, "w") as f:
    json.dump(meta, f, indent=2, default=str)
  os.replace(tmp, os.path.join(run_dir, "config.json"))


def read_config(run_dir: str) -> dict:
  with open(os.path.join(run_dir, "config.json")) as f:
    return json.load(f)


def find_llp(run_dir: str, recorded: str) -> str:
  """The LLP run a transfer run was trained over: the path recorded in its config.json or, when
  the runs were moved together (copied back from a GPU machine, say), the folder of that name
  beside ``run_dir``, or inside it (``LLP_IN_RUN``, unpacked there from an archive). A one-line
  error names the places when none holds it."""
  name = os.path.basename(os.path.normpath(recorded))
  beside = os.path.join(os.path.dirname(os.path.abspath(run_dir)), name)
  inside = os.path.join(run_dir, LLP_IN_RUN)
  places = [recorded, beside] + ([inside] if name == LLP_IN_RUN else [])
  for path in places:
    if os.path.isfile(os.path.join(path, "config.json")):
      return path
  raise ValueError(f"the LLP of {run_dir} is gone: it is neither at {recorded} nor at "
                   f"{' nor at '.join(places[1:])}, and its frozen params are needed")


# An LLP given as an archive of its pretrain run (a run directory packed with `tar czf`, as the
# GPU sessions' committed docs/*/pre.tgz): unpacked into the transfer's run directory, under this
# name, so that the run holds the LLP it was trained over (resume and render find it there).
LLP_IN_RUN = "llp_run"
ARCHIVE_SUFFIXES = (".tgz", ".tar.gz", ".tar")


def is_archive(path: str) -> bool:
  return os.path.isfile(path) and path.lower().endswith(ARCHIVE_SUFFIXES)


def unpack_archive(archive: str, option: str) -> str:
  """Unpacks ``archive`` into a fresh temporary folder, removed when the process exits, and
  returns the folder holding its contents (named after the archive, so that the runs inside keep
  a telling path). A one-line ValueError, naming ``option``, for an archive that cannot be read
  or holds a member that would land outside the folder (an absolute path, '..', a link)."""
  import atexit
  import shutil
  import tarfile
  import tempfile
  name = os.path.basename(archive)
  for suffix in ARCHIVE_SUFFIXES:
    if name.lower().endswith(suffix):
      name = name[:-len(suffix)] or "archive"
      break
  try:
    with tarfile.open(archive) as tar:
      members = tar.getmembers()
      for m in members:
        parts = m.name.replace("\\", "/").split("/")
        if m.name.startswith(("/", "\\")) or ".." in parts or not (m.isfile() or m.isdir()):
          raise ValueError(f"{option} {archive}: refusing to unpack {m.name!r} (an absolute path, "
                           "'..', a link or a device would land outside the run)")
      tmp = tempfile.mkdtemp(prefix="hyperjax-archive-")
      atexit.register(shutil.rmtree, tmp, True)
      folder = os.path.join(tmp, name)
      extra = {"filter": "data"} if hasattr(tarfile, "data_filter") else {}
      tar.extractall(folder, members=members, **extra)
  except (tarfile.TarError, EOFError, OSError) as e:   # EOFError: a truncated gzip stream
    why = (str(e).splitlines() or [""])[0].rstrip(":") or type(e).__name__   # tarfile's is long
    raise ValueError(f"{option} {archive} cannot be read as a tar archive: {why}") from None
  return folder


def unpack_llp_archive(archive: str, option: str = "--llp") -> str:
  """The one pretrain run (a folder with config.json and llp/) in ``archive``, unpacked by
  ``unpack_archive``; ``adopt_llp`` moves it into the transfer's run directory. A one-line
  ValueError where ``unpack_archive`` gives one, or for an archive of no run or of several."""
  folder = unpack_archive(archive, option)
  runs = sorted(d for d, dirs, files in os.walk(folder) if "config.json" in files and "llp" in dirs)
  if len(runs) != 1:
    found = ", ".join(os.path.relpath(r, folder) for r in runs)
    raise ValueError(f"{option} {archive} holds {len(runs) or 'no'} pretrain run"
                     f"{'s' if len(runs) > 1 else ''} (a folder with config.json and llp/)"
                     + (f": {found}; unpack it and pass one" if runs else ""))
  return runs[0]


def adopt_llp(unpacked: str, run_dir: str) -> str:
  """Moves an unpacked LLP run into ``run_dir`` as ``LLP_IN_RUN``; returns its new path."""
  import shutil
  dest = os.path.join(run_dir, LLP_IN_RUN)
  if os.path.isdir(dest):   # an earlier run's, in an --out given with --force
    shutil.rmtree(dest)
  shutil.move(unpacked, dest)
  return dest


class MetricsWriter:
  """Appends rows to ``metrics.csv`` (each block with one write + fsync, so a kill never leaves a
  torn row behind a complete one) and mirrors them to TensorBoard."""

  def __init__(self, run_dir: str, tensorboard: bool = True):
    self.path = os.path.join(run_dir, "metrics.csv")
    if not os.path.exists(self.path):
      with open(self.path, "w") as f:
        f.write(",".join(METRIC_COLUMNS) + "\n")
    self.tb = None
    if tensorboard:
      try:
        from tensorboardX import SummaryWriter
        self.tb = SummaryWriter(os.path.join(run_dir, "tb"))
      except ImportError:
        self.tb = None

  def write(self, rows: list[dict]) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, METRIC_COLUMNS, extrasaction="ignore", lineterminator="\n")
    for row in rows:
      w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
    with open(self.path, "a") as f:
      f.write(buf.getvalue())
      f.flush()
      os.fsync(f.fileno())
    if self.tb is not None:
      for row in rows:
        tag = f"{row['method']}/{row['direction']}/seed{row['seed']}"
        for key in ("eval_return", "eval_speed", "eval_task_velocity", "critic_loss",
                    "actor_loss", "q", "train_reward"):
          value = row.get(key)
          if isinstance(value, float) and value == value:
            self.tb.add_scalar(f"{key}/{tag}", value, row["env_steps"])
      self.tb.flush()

  def size(self) -> int:
    return os.path.getsize(self.path)

  def truncate(self, size: int) -> None:
    """Cuts metrics.csv back to ``size`` bytes (its size at a checkpoint) before resuming."""
    with open(self.path, "r+") as f:
      f.truncate(size)

  def close(self) -> None:
    if self.tb is not None:
      self.tb.close()


def read_metrics(path: str) -> list[dict]:
  """Rows of a metrics.csv; a torn last line (no newline) is dropped."""
  with open(path) as f:
    text = f.read()
  if text and not text.endswith("\n"):
    text = text[: text.rfind("\n") + 1]
  rows = list(csv.DictReader(io.StringIO(text)))
  for row in rows:
    for k, v in row.items():
      if k in ("method", "direction"):
        continue
      try:
        row[k] = float(v) if k not in ("seed", "env_steps") else int(float(v))
      except (TypeError, ValueError):
        pass
  return rows
