"""The protocol's prediction (PROTOCOL.md section 5): the adaptive mixer's bandit (lerobot_telecatch.daim.adaptive_arms)
with and without say_budget = 0.02, in Bernoulli worlds whose arms (none, daim, daim beta_v=1) catch at session 15's
seed-100 rates (results/session15_adaptive/tables.md), 300 sessions of 300 episodes each. `python sim_prediction.py`."""
import random
import statistics

from lerobot_telecatch.daim.adaptive_arms import ThompsonArms

WORLDS = {"linker16 expert": [0.903, 0.507, 0.563], "linker16 novice": [0.907, 0.517, 0.363],
          "shadow expert": [0.933, 0.930, 0.940], "shadow independent": [0.933, 0.927, 0.920],
          "shadow novice": [0.933, 0.933, 0.790]}


def session(rates, budget, seed, n=300):
    world, bandit, picks = random.Random(100 + seed), ThompsonArms(len(rates), seed=seed), []
    for _ in range(n):
        arm = bandit.choose(0.02, budget)
        picks.append(arm)
        bandit.update(arm, [world.random() < rates[arm]])
    return picks


for name, rates in WORLDS.items():
    for budget in (None, 0.02):
        runs = [session(rates, budget, seed) for seed in range(300)]
        deficit = sorted(100 * sum(rates[0] - rates[a] for a in p) / 300 for p in runs)
        share = [statistics.mean(p.count(i) / 300 for p in runs) for i in range(3)]
        print(f"{name}, say_budget {budget}: expected points below the policy alone: mean {statistics.mean(deficit):.2f}, "
              f"90th percentile {deficit[270]:.2f}; arm shares none/daim/beta_v=1 {[round(x, 2) for x in share]}")
