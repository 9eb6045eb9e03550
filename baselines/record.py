"""Source-checkout alias of ``aecom_gym.baselines.record``: ``python -m baselines.record`` runs
its ``main``; imported, ``baselines.record`` is that module."""

import sys

from aecom_gym.baselines import record

if __name__ == "__main__":
    raise SystemExit(record.main())
# the module object itself, not a copy: its private names, monkeypatching and isinstance agree
sys.modules[__name__] = record
