"""The training pieces several stages share, as plain functions of typed configs that know nothing of the
pipeline: the imitation task from the `env` params and a stage's clips (`task`), the clips themselves
(`clips`), resuming a run (`resume`), the trainer's metrics (`metrics`), and DAgger's student (`student`) and
rollouts (`dagger`). Nothing is imported here: a stage's DVC deps are the modules it imports, so a stage that
uses one module does not re-run when another changes."""
