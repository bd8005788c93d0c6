"""The peer of `cargo bench -p replay --bench prioritized` (per_1e6/sample_update_32):
cpprb's PrioritizedReplayBuffer at capacity 10^6 (full), alpha 1 (the thesis's
exponent), beta 0.4, one stratified batch of 32 plus the priority update of
those 32 slots per iteration.

Run on the same machine, beside the Rust benchmark:
    pip install cpprb
    python3 crates/replay/benches/cpprb_peer.py
Prints the median and the best of several timed repetitions, in microseconds
per iteration.
"""

import statistics
import time

import numpy as np
from cpprb import PrioritizedReplayBuffer

CAPACITY = 1_000_000
BATCH = 32
ITERATIONS = 20_000
REPEATS = 7


def main() -> None:
    rng = np.random.default_rng(1)
    rb = PrioritizedReplayBuffer(
        CAPACITY,
        {"obs": {"dtype": np.int64}, "act": {"dtype": np.int64}, "rew": {},
         "next_obs": {"dtype": np.int64}, "done": {}},
        alpha=1.0,
    )
    k = np.arange(CAPACITY)
    rb.add(obs=k % 10_000, act=k % 4, rew=np.where(k % 97 == 0, 100.0, -1.0),
           next_obs=(k + 1) % 10_000, done=np.zeros(CAPACITY))
    # Spread the priorities, as the Rust benchmark does.
    rb.update_priorities(np.arange(CAPACITY), rng.random(CAPACITY) * 10.0 + 1e-6)
    per_iteration = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        for _ in range(ITERATIONS):
            sample = rb.sample(BATCH, beta=0.4)
            rb.update_priorities(sample["indexes"], rng.random(BATCH) * 10.0 + 1e-6)
        per_iteration.append((time.perf_counter() - start) / ITERATIONS * 1e6)
    from importlib.metadata import version
    print(f"cpprb {version('cpprb')} PrioritizedReplayBuffer, capacity {CAPACITY}, batch {BATCH}")
    print(f"sample + update_priorities: median {statistics.median(per_iteration):.2f} us, "
          f"best {min(per_iteration):.2f} us per iteration ({REPEATS} x {ITERATIONS})")


if __name__ == "__main__":
    main()
