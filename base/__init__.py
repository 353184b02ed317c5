"""What every layer of roughgen uses, below the models: where a project's folders are (:mod:`base.project`,
:mod:`base.paths`), the writes roughgen owns (:mod:`base.owned`), running a tool (:mod:`base.proc`), the
error a user can fix (:mod:`base.errors`), the contracts between Python and C (:mod:`base.contract`) and the
one way to tell the user something (:mod:`base.say`). It imports nothing of roughgen's above it."""
