"""uniexo: unified multi-skill musculoskeletal policies and a co-adapted hip-exoskeleton controller.

Heavy dependencies (mujoco, mjlab, torch, mlflow) are imported inside the modules that need them,
so that `import uniexo` and `uniexo --help` stay fast.
"""

__version__ = "0.1.0"
