"""Loads a GPU session's seeds.py (docs/gpu-*/seeds.py) as a module, for a later session's script
to reuse its readers and rows; a script's printing runs only when it is run itself."""
import importlib.util
import os

DOCS = os.path.dirname(os.path.abspath(__file__))


def session(folder):
  """docs/<folder>/seeds.py as a module."""
  spec = importlib.util.spec_from_file_location(
      folder.replace("-", "_"), os.path.join(DOCS, folder, "seeds.py"))
  module = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(module)
  return module
