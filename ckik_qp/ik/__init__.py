"""The IK loop, its engines and the strategy contract.

:mod:`.strategy` (the :class:`Strategy` contract), :mod:`.compiled_step` (the
compiled-step ABI), :mod:`.registry` (names and plugins), :mod:`.rules` (the
rules of a run, written once), :mod:`.engine` (the compiled and Python drivers),
:mod:`.loop` (:func:`solve`), :mod:`.batch` (:func:`solve_batch`),
:mod:`.tracking` (following a path), :mod:`.results` and :mod:`.settings`.
"""
