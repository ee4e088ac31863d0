"""Shared helpers of every layer: :mod:`~airship_gym.util.validation` (the input checks of the
public entry points and their error contract), :mod:`~airship_gym.util.io` (atomic writes) and
:mod:`~airship_gym.util.plotting` (matplotlib, imported lazily)."""
