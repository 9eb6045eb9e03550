"""Source-checkout alias of ``aecom_gym.baselines.search``: ``python -m baselines.search`` runs its
``main``; imported, ``baselines.search`` is that module."""

import sys

from aecom_gym.baselines import search

if __name__ == "__main__":
    raise SystemExit(search.main())
# the module object itself, not a copy: its private names, monkeypatching and isinstance agree
sys.modules[__name__] = search
