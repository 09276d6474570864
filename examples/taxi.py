"""A user's own task in a few lines: Gymnasium's Taxi from four hand-written skills (docs/user-task.md)."""
from collections import deque

import gymnasium as gym
import numpy as np

from skillweave import (Composer, ComposerConfig, ExplorationSchedule, GoalScoreEstimator, GSEConfig, GymStateEncoder,
                        RetrievalModel, Skill, collect_activations, run_sequence)

NAMES = ("to_passenger", "pick_up", "to_destination", "drop_off")


class Success(gym.Wrapper):  # Taxi terminates only on a correct drop-off; the composer reads info["success"]
    def step(self, a):
        obs, r, term, trunc, info = self.env.step(a)
        return obs, r, term, trunc, {**info, "success": term}


def cells(taxi, s):  # the taxi's cell, where the passenger waits (None once picked up), the destination
    row, col, p, d = taxi.decode(s)
    return (row, col), (taxi.locs[p] if p < 4 and p != d else None), taxi.locs[d]


class TaxiSkill(Skill):
    def __init__(self, name, taxi):  # path-finding reads the env's transition table, by design
        super().__init__(name, gym.spaces.Discrete(500), gym.spaces.Discrete(6))
        self.taxi, self.move = taxi, name.startswith("to_")

    def goal(self, s):  # the cell a move heads for
        here, passenger, destination = cells(self.taxi, s)
        return destination if self.name == "to_destination" else passenger or here

    def observe(self, s): return int(s)
    def can_start(self, s): return True  # every skill may start anywhere: the composer has to choose
    def done(self, s): return self.move and cells(self.taxi, s)[0] == self.goal(s)  # checked before acting
    def termination(self, s): return float(not self.move or self.done(s))

    def act(self, s):  # the first move of a shortest path (breadth-first search), or pick up / drop off
        goal, seen, todo = self.goal(s), {s}, deque((self.taxi.P[s][a][0][1], a) for a in range(4))
        while self.move and todo:
            u, first = todo.popleft()
            if cells(self.taxi, u)[0] == goal:
                return first
            if u not in seen:
                seen.add(u)
                todo.extend((self.taxi.P[u][a][0][1], first) for a in range(4))
        return 4 if self.name == "pick_up" else 5


SPACE = gym.spaces.Tuple([gym.spaces.Discrete(2), gym.spaces.Discrete(2), gym.spaces.Box(0, 8, (1,))])


def features(taxi, s):  # the planning state, in SPACE: carrying?, delivered?, cells to the next target
    (row, col), passenger, destination = cells(taxi, s)
    (r, c), (p, d) = passenger or destination, taxi.decode(s)[2:]
    return int(p == 4), int(p == d), [abs(row - r) + abs(col - c)]


def main(n_demos=5, n_collect=60, n_eval=50, epochs=1500):
    env = Success(gym.make("Taxi-v4"))
    skills = [TaxiSkill(n, env.unwrapped) for n in NAMES]
    enc = GymStateEncoder(SPACE, preprocess=lambda s: features(env.unwrapped, s))  # observation -> vector
    demos = [run_sequence(env, skills, NAMES, enc, seed) for seed in range(n_demos)]  # scripted demonstrations
    gse = GoalScoreEstimator(GSEConfig.for_vectors(epochs=epochs))
    gse.fit(demos)
    log, _ = collect_activations(env, skills, enc, range(100, 100 + n_collect),
                                 ExplorationSchedule(epsilon=0.3, max_activations=8, sequences=(NAMES,)))
    for s in skills:
        s.dynamics = RetrievalModel(log[s.name], n_phases=10, k=3, spec=enc.spec)
    composer = Composer(skills, gse, enc, ComposerConfig(n_samples=6, max_activations=12, stall_cooldown=1))
    traces = [composer.run(env, seed=1000 + i) for i in range(n_eval)]  # held-out seeds
    rate = float(np.mean([t.success for t in traces]))
    print(f"composed success rate on {n_eval} held-out seeds: {rate:.2f}")
    return rate, traces


if __name__ == "__main__":
    main()
