"""Symbolic robot models, found by :mod:`codegen.registry` in the project's models folder.

The project is :mod:`base.project`'s.

A model is a folder there, named as the model (its C prefix):

- a Python package whose ``__init__.py`` defines ``load() -> ModelDef`` (a CasADi model), or
- a folder holding ``model.urdf`` (and ``frames.toml``) and no ``__init__.py``: a URDF model, its
  dynamics from the URDF alone (:mod:`models.common.urdf_model`).

Folders starting with ``.`` or ``_`` are skipped (half-written folders, caches). In the roughgen
checkout the folder is this package, so its robots import as ``models.<name>``; a user project's
packages are imported under the package name :data:`PROJECT_PACKAGE` and refer to their own modules
relatively (``from .params import load_params``).
"""
