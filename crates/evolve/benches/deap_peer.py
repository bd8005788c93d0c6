"""The DEAP peer of `cargo bench -p evolve --bench evolve` (onemax_deap_workload):
Algorithm 8 (thesis ch. 6) on OneMax written with DEAP's toolbox, one Python
object per agent, the way DEAP programs are written: Na = 100 agents, each a
single random element of {0, 1}, L = 4, Pm = 0.2 (additive or subtractive
with equal probability), 60 generations, extinction above 10^4 agents
keeping the 10^3 most complex (ties broken at random: shuffle, then DEAP's
selBest, which sorts stably by fitness = length).

Run on the same machine, beside the Rust benchmark:
    pip install deap
    python3 crates/evolve/benches/deap_peer.py
Prints agent generations per run (the sum over generations of the
population stepped) and the throughput in agent generations per second
(median of several runs).
"""

import random
import statistics
import time

from deap import base, creator, tools

E = [0, 1]
NA, L, PM, GENERATIONS = 100, 4, 0.2, 60
THRESHOLD, SURVIVORS = 10_000, 1_000
REPEATS = 20

creator.create("Complexity", base.Fitness, weights=(1.0,))
creator.create("Agent", list, fitness=creator.Complexity, lifetime=L)

toolbox = base.Toolbox()
toolbox.register("element", random.choice, E)
toolbox.register("agent", tools.initRepeat, creator.Agent, toolbox.element, n=1)
toolbox.register("population", tools.initRepeat, list, toolbox.agent)


def replicates(agent):
    return len(agent) > 0 and all(e == 1 for e in agent)


def mutate_add(agent):
    agent.append(random.choice(E))
    return (agent,)


def mutate_sub(agent):
    del agent[random.randrange(len(agent))]
    return (agent,)


toolbox.register("replicates", replicates)
toolbox.register("mutate_add", mutate_add)
toolbox.register("mutate_sub", mutate_sub)


def extinction(population):
    random.shuffle(population)
    for a in population:
        a.fitness.values = (len(a),)
    return tools.selBest(population, SURVIVORS)


def run(seed):
    random.seed(seed)
    population = toolbox.population(n=NA)
    for a in population:
        a.lifetime = L
    work = 0
    for _ in range(GENERATIONS):
        work += len(population)
        nxt = []
        for agent in population:
            if not toolbox.replicates(agent):
                continue
            child = toolbox.clone(agent)
            child.lifetime = L
            if random.random() < PM:
                if random.random() < 0.5:
                    toolbox.mutate_add(child)
                else:
                    toolbox.mutate_sub(child)
            nxt.append(child)
            agent.lifetime -= 1
            if agent.lifetime > 0:
                nxt.append(agent)
        population = nxt
        if len(population) > THRESHOLD:
            population = extinction(population)
    return work


def main():
    times, works = [], []
    for r in range(REPEATS):
        start = time.perf_counter()
        works.append(run(r))
        times.append(time.perf_counter() - start)
    from importlib.metadata import version
    per_s = [w / t for w, t in zip(works, times)]
    print(f"DEAP {version('deap')}: OneMax, Na {NA}, L {L}, Pm {PM}, {GENERATIONS} generations, "
          f"extinction above {THRESHOLD} keeping {SURVIVORS}")
    print(f"mean {statistics.mean(works):.0f} agent generations per run; "
          f"run time median {statistics.median(times) * 1e3:.1f} ms; "
          f"throughput median {statistics.median(per_s):.3e} agent generations/s ({REPEATS} runs)")


if __name__ == "__main__":
    main()
