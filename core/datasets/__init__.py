"""Datasets, torch-free: the catalog and the layouts, splits, checks, snapshots and uploads every reader shares.

- :mod:`.catalog`: which datasets a search may name, and where their files are;
- :mod:`.layouts`: the published layouts (UMD, IIT-AFF, ``folder``) and their shared rules;
- :mod:`.splits`: split assignment by group;
- :mod:`.check`: a tree checked file by file before it enters the catalog;
- :mod:`.snapshot`: the fingerprint a search records and every worker checks;
- :mod:`.archives` and :mod:`.upload`: a team's uploaded archive unpacked into a catalog entry.

The worker's loaders (torch) are :mod:`worker.datasets`; they read these rules.
"""
