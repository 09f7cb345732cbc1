"""Demonstrations -> training -> evaluation of a skill's learned policy (RASNet-GMM).

* :func:`collect`: the scripted expert on seeded scenes, recorded (format:
  :mod:`skillgraph.demos.dataset`), resumable;
* :func:`load_demos`: a dataset as a :class:`~skillgraph.policy.DemoDataset`;
* :func:`train_skill`: a checkpoint from a dataset (:func:`skillgraph.policy.train`);
* :func:`evaluate`: Acc_s, Acc_t and Acc on unseen seeds, with the ``rasnet`` policy.

This package drives the simulator, the runtime and the policy; nothing below it imports it.
Its names load on first use, so the CLI can register the commands without importing torch.
"""

from importlib import import_module

_EXPORTS = {
    "CollectResult": "collecting", "collect": "collecting", "EvalResult": "evaluation",
    "evaluate": "evaluation", "Demos": "loading", "load_demos": "loading",
    "train_skill": "training",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(import_module(f"skillgraph.demos.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'skillgraph.demos' has no attribute {name!r}")
