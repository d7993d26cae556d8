"""Upper bounds that keep a typo from exhausting memory or time before a run starts.

Shared by the config's checks (:mod:`ddpg_lib.run.config`) and the replay buffer's
(:mod:`ddpg_lib.core.replay`), which this module sits below: a seed must fit torch's and numpy's
seeding, and a buffer of 10^8 Hopper transitions already takes 13 GB.
"""

MAX_SEED = 2**32 - 1
MAX_STEPS = 10**9
MAX_BATCH = 65_536
MAX_BUFFER = 100_000_000
