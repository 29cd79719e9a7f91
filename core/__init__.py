"""The core of affnas, shared by the API process (``server``) and the training process (``worker``).

Settings, the SQL schema and sessions (``core.db``), the state vocabulary, the training
recipe and results, the dataset catalog, the planner (the only writer of state), the
orchestrator (transactions, then the queue), the queue itself and the reconciler.
Torch-free: the server imports it without loading torch.
"""
