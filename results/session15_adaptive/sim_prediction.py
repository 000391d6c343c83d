"""The protocol's prediction (section 5): the adaptive mixer's bandit (lerobot_telecatch.daim.adaptive_arms) in a
Bernoulli world whose arms catch at session 14's seed-0 rates. `python sim_prediction.py`."""
import random
import statistics

from lerobot_telecatch.daim.adaptive_arms import ThompsonArms

WORLDS = {"shadow novice": [0.897, 0.897, 0.753], "shadow expert": [0.897, 0.900, 0.943],
          "linker16 expert (beta_v=1 taken as 0.5)": [0.907, 0.59, 0.5]}


def session(rates, margin, seed, n=300):
    world, bandit, picks = random.Random(100 + seed), ThompsonArms(len(rates), seed=seed), []
    for _ in range(n):
        arm = bandit.choose(margin)
        picks.append(arm)
        bandit.update(arm, [world.random() < rates[arm]])
    return picks


for name, rates in WORLDS.items():
    runs = [session(rates, 0.02, seed) for seed in range(200)]
    share = [statistics.mean(p.count(i) / 300 for p in runs) for i in range(3)]
    rate = statistics.mean(sum(rates[a] for a in p) / 300 for p in runs)
    print(f"{name}: mean catch rate {100 * rate:.1f}; arm shares none/daim/beta_v=1 {[round(x, 2) for x in share]}")
