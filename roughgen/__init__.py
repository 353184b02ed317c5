"""roughgen's public model API: everything a model package in a project of your own may import.

- :class:`ModelDef`: a model: its name (the C prefix, the name of its folder), its named
  ``casadi.Function``s, its controllers, and per function a sampler of realistic inputs.
- :class:`Controller`: a function with persistent memory, generated as ``<model>_<name>_step()``:
  ``memory`` maps each memory input to the output holding its next value, ``initial`` gives the
  memory's first values, ``safe_output`` the value each output takes when a tick's inputs, memory
  or outputs are not finite (the step then returns a non-zero status), ``sample`` draws one
  realistic set of step inputs (golden vectors for the target, benchmarks, fuzzing seeds).
- :data:`Sampler` / :data:`Inputs`: ``rng -> {input name: array}``. The checks compare the C with
  CasADi on these inputs, so draw what the robot will see (a unit quaternion, not a random one).
- :mod:`params` (``read_toml``, ``num``, ``vec``, ``fraction``, ``integer``, ``reject_unknown``,
  ``ParamError``): reading ``params.toml`` with errors that name the section and key, and
  unknown keys refused with the nearest known name.
- :func:`clip`: a command limited to ``[lo, hi]`` that lets NaN through to the step's finite check.
- :func:`load_urdf`: the model of a folder's ``model.urdf`` (and ``frames.toml``), as ``generate --urdf``
  makes it: a model package of your own beside its URDF can return it with a controller added.

The checks a project's tests run are in :mod:`roughgen.checks`; the command line is
:mod:`roughgen.cli`. Nothing else of roughgen is needed by a model, and nothing else is promised to
stay.
"""

from models.common import params
from models.common.linalg import clip
from models.common.spec import Controller, Inputs, ModelDef, Sampler
from models.common.urdf_model import load as load_urdf

__all__ = ["Controller", "Inputs", "ModelDef", "Sampler", "clip", "load_urdf", "params"]
