"""The MiniSom peer of `cargo bench -p som-transfer --bench som`: the same
maps, data sizes, distances and iteration counts, timed on the same machine.

- kb_8x8_cosine: an 8 x 8 map over 1836-dimensional weight vectors
  (204 features x 9 actions), cosine distance, Gaussian neighbourhood,
  1000 single-sample iterations over 65 inputs (a knowledge-base update:
  64 nodes plus one new task).
- epoch_25x15_euclidean: one epoch of the public SOM benchmark job,
  16,000 samples x 300 features, a 25 x 15 map, Euclidean distance.
- lookup_8x8_cosine: the node most similar to one weight vector (MiniSom's
  `winner(x)` with cosine activation) on an 8 x 8 map of 1836-dimensional
  nodes.

Run beside the Rust benchmark:
    pip install minisom
    python3 crates/som-transfer/benches/minisom_peer.py
Prints the median and the best of several timed repetitions.
"""

import statistics
import time
from importlib.metadata import version

import numpy as np
from minisom import MiniSom


def timed(make, train, repeats):
    times = []
    for _ in range(repeats):
        som = make()
        start = time.perf_counter()
        train(som)
        times.append(time.perf_counter() - start)
    return statistics.median(times), min(times)


def main() -> None:
    rng = np.random.default_rng(7)
    print(f"minisom {version('minisom')}, numpy {np.__version__}")

    inputs = rng.random((65, 1836)) * 2.0 - 1.0
    w0 = rng.random((8, 8, 1836))

    def make_kb():
        som = MiniSom(8, 8, 1836, sigma=1.0, learning_rate=0.5,
                      activation_distance="cosine", random_seed=1)
        som._weights = w0.copy()
        return som

    med, best = timed(make_kb, lambda s: s.train(inputs, 1000, random_order=True), 5)
    print(f"kb_8x8_cosine (1000 iterations): median {med * 1e3:.1f} ms, best {best * 1e3:.1f} ms "
          f"({med / 1000 * 1e6:.0f} us per iteration)")

    som = make_kb()
    target = rng.random(1836) * 2.0 - 1.0
    calls = []
    for _ in range(7):
        start = time.perf_counter()
        for _ in range(1000):
            som.winner(target)
        calls.append((time.perf_counter() - start) / 1000)
    print(f"lookup_8x8_cosine (winner): median {statistics.median(calls) * 1e6:.1f} us, "
          f"best {min(calls) * 1e6:.1f} us per call")

    data = rng.random((16000, 300))
    w1 = rng.random((25, 15, 300))

    def make_epoch():
        som = MiniSom(25, 15, 300, sigma=1.0, learning_rate=0.5,
                      activation_distance="euclidean", random_seed=1)
        som._weights = w1.copy()
        return som

    med, best = timed(make_epoch, lambda s: s.train(data, 1, use_epochs=True, random_order=True), 3)
    print(f"epoch_25x15_euclidean (16000 samples x 300): median {med:.2f} s, best {best:.2f} s "
          f"({med / 16000 * 1e6:.0f} us per sample)")


if __name__ == "__main__":
    main()
