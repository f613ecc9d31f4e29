"""Zips saved by earlier versions of ActSafe: what they hold, read as the current settings.

Before 0.2 the planner's and the ensemble's settings were ``ActSafe``'s own arguments. Such a zip holds them as
attributes of the algorithm and in ``policy_kwargs["planner_kwargs"]``, names ``n_elites`` ``n_model_elites``, and lacks
settings that came later with another default. These functions turn that into :class:`ActSafePolicy`'s arguments, so
the zip loads and plans as it did (``tests/test_committed_zips.py`` checks every committed zip).
"""

from __future__ import annotations

from typing import Any

#: ActSafePolicy's arguments that old zips hold by another name
RENAMED_ARGUMENTS = {"n_model_elites": "n_elites"}
#: what such a zip planned with where it lacks a setting that came later with another default
_LEGACY_DEFAULTS = {"reward_likelihood": "gaussian", "confirm_draws": 0, "target_transform": None}
#: attributes that old zips hold beside their ``policy_kwargs`` and that are dropped on load
_LEGACY_ATTRIBUTES = (
    "planner_kwargs",
    "n_members",
    "n_model_elites",
    "cost_likelihood",
    "reward_likelihood",
    "cost_pessimism",
    "pessimism",
    "target_transform",
)
#: the ensemble's fit settings, which old zips hold as attributes of the algorithm
_LEGACY_FIT_ATTRIBUTES = ("model_epochs", "model_patience", "holdout_fraction", "weight_decay")


def upgrade_policy_kwargs(policy_kwargs: dict[str, Any]) -> dict[str, Any]:
    """:class:`ActSafePolicy`'s arguments from the ``policy_kwargs`` of a zip saved before the planner's settings were
    its own arguments; a setting such a zip lacks takes the value it planned with (a learned reward variance, no
    confirmation, Δs). Current arguments are returned as they are, in a new dict.

    :param policy_kwargs: the saved ``policy_kwargs``
    :return: the policy's keyword arguments
    """
    if "planner_kwargs" not in policy_kwargs:
        return dict(policy_kwargs)
    upgraded = {RENAMED_ARGUMENTS.get(key, key): value for key, value in policy_kwargs.items() if key != "planner_kwargs"}
    upgraded.update(policy_kwargs["planner_kwargs"] or {})
    for key, value in _LEGACY_DEFAULTS.items():
        upgraded.setdefault(key, value)
    return upgraded


def upgrade_saved_attributes(attributes: dict[str, Any], policy_kwargs: dict[str, Any]) -> dict[str, Any]:
    """The policy's keyword arguments of a loaded ``ActSafe``, with the old settings removed from its ``attributes``.

    :param attributes: the algorithm's ``__dict__`` as ``load`` set it; its legacy settings are removed from it
    :param policy_kwargs: its ``policy_kwargs``
    :return: :class:`ActSafePolicy`'s arguments
    """
    upgraded = upgrade_policy_kwargs(policy_kwargs)
    for attribute in _LEGACY_ATTRIBUTES:
        attributes.pop(attribute, None)
    for attribute in _LEGACY_FIT_ATTRIBUTES:
        if attribute in attributes:
            upgraded.setdefault(attribute, attributes.pop(attribute))
    return upgraded
