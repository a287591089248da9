"""The Python package against PettingZoo's own tests and against `marlas sim`."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

import marlas
from conftest import REPO, shared_data

SHIPPED = REPO / "agent" / "policies" / "marlas.bin"


@pytest.mark.parametrize(
    "keys",
    [
        dict(field="cshape", agents=4, seed=5),
        dict(agents=5, fail=["1@30", "3@1"], comm_fail_at=50),
        dict(field="mog", size=(12, 16), agents=3, observations="maps", infos="mask", horizon=60),
    ],
    ids=["cshape", "failures", "maps"],
)
def test_pettingzoo_parallel_api(keys):
    parallel_api_test(marlas.parallel_env(**keys), num_cycles=1000)


def test_pettingzoo_parallel_seed():
    parallel_seed_test(lambda: marlas.parallel_env(field="cshape", agents=4, fail=["2@40"]))


def test_observations_stay_in_their_spaces_and_failures_remove_agents():
    env = marlas.parallel_env(agents=5, fail=["1@30", "4@0"], horizon=80)
    rng = np.random.default_rng(3)
    for seed in range(3):
        obs, infos = env.reset(seed=seed)
        assert env.agents == ["robot_0", "robot_1", "robot_2", "robot_3"], "robot_4 fails at tick 0"
        steps = 0
        while env.agents:
            for a, o in obs.items():
                assert env.observation_space(a).contains(o), (a, o.min(), o.max())
            actions = {a: int(rng.integers(8)) for a in env.agents}
            obs, rew, term, trunc, infos = env.step(actions)
            steps += 1
            assert set(rew) == set(actions)
            if steps == 30:
                assert term["robot_1"] and not trunc["robot_1"]
                assert "robot_1" not in env.agents
        assert steps == 80 and all(trunc[a] for a in trunc)
        summary = infos["robot_0"]["summary"]
        assert summary["failed_robots"] == [1, 4]
        assert summary == env.summary()


def test_the_same_seed_and_actions_give_the_same_episode_and_another_seed_another():
    def episode(seed):
        env = marlas.parallel_env(agents=4)
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(0)
        rewards = []
        while env.agents:
            obs, rew, *_ = env.step({a: int(rng.integers(8)) for a in env.agents})
            rewards.append([rew[a] for a in sorted(rew)])
        return env.trajectories(), rewards

    assert episode(7) == episode(7)
    assert episode(7)[0] != episode(8)[0]


def _sim_trajectories(path):
    out: dict[int, list[tuple[int, int]]] = {}
    with open(path) as f:
        for row in csv.DictReader(f):
            out.setdefault(int(row["robot"]), []).append((int(row["row"]), int(row["col"])))
    return [out[r] for r in sorted(out)]


def test_sim_gives_the_summary_of_marlas_sim(tmp_path, run_marlas):
    out = tmp_path / "cli"
    run_marlas("sim", "--field", "cshape", "--agents", "4", "--seed", "5", "--out", str(out))
    cli = json.loads((out / "summary.json").read_text())
    mine = marlas.sim(field="cshape", agents=4, seed=5)
    assert mine["discounted_reward"] == cli["discounted_reward"]
    assert mine == cli
    # With out= the output folder is marlas sim's, byte for byte.
    marlas.sim(field="cshape", agents=4, seed=5, out=tmp_path / "py")
    for f in ["summary.json", "trajectories.csv", "ticks.jsonl", "spec.toml"]:
        assert (tmp_path / "py" / f).read_bytes() == (out / f).read_bytes(), f


@pytest.mark.parametrize(
    "flags",
    [
        ["--field", "cshape", "--agents", "4", "--seed", "5"],
        ["--field", "@lux_elev_wgs84.tif", "--agents", "3", "--seed", "2", "--fail", "1@40"],
    ],
    ids=["cshape", "lux-walls-failure"],
)
def test_stepping_the_env_with_the_policys_moves_reproduces_marlas_sim(tmp_path, run_marlas, flags):
    # The shipped policy under rules that deploy it by argmax and without the decision-time
    # search (its file records the `split` start rule, which ranks the policy's probabilities, and
    # `search`, which re-weights them): an outside policy's argmax is then exactly the robots' own
    # choice.
    policy = marlas.load_policy(SHIPPED)
    policy.rules = dict(policy.rules, act="argmax", search=0)
    path = tmp_path / "argmax.bin"
    marlas.save_policy(path, policy)
    flags = [str(shared_data(f[1:])) if f.startswith("@") else f for f in flags]
    run_marlas("sim", *flags, "--policy", str(path), "--out", str(tmp_path / "cli"))
    want = _sim_trajectories(tmp_path / "cli" / "trajectories.csv")
    cli = json.loads((tmp_path / "cli" / "summary.json").read_text())

    keys = dict(zip([f.lstrip("-") for f in flags[::2]], flags[1::2]))
    keys["agents"], keys["seed"] = int(keys["agents"]), int(keys["seed"])
    if "fail" in keys:
        keys["fail"] = [keys["fail"]]
    env = marlas.parallel_env(policy=path, **keys)
    assert env.rules["act"] == "argmax"
    obs, infos = env.reset()
    masked = 0
    while env.agents:
        actions = {a: policy.act(obs[a], infos[a]["action_mask"]) for a in env.agents}
        masked += sum(int(infos[a]["action_mask"].min() == 0) for a in env.agents)
        obs, rew, term, trunc, infos = env.step(actions)
    assert env.trajectories() == want
    mine = env.summary()
    for k in ["discounted_reward", "pairwise_overlap", "coverage", "comm_volume", "failed_robots"]:
        assert mine[k] == cli[k], k
    if "lux" in flags[1]:
        assert masked > 0, "robots stood next to nodata cells"


def test_policy_files_round_trip_byte_for_byte(tmp_path):
    policy = marlas.load_policy(SHIPPED)
    assert [w.shape for w in policy.weights] == [(49, 128), (128, 128), (128, 8)]
    assert policy.layout == "basic" and policy.inputs == 49 and policy.rules["avoidance"] == "marlas"
    marlas.save_policy(tmp_path / "copy.bin", policy)
    assert (tmp_path / "copy.bin").read_bytes() == SHIPPED.read_bytes()
    assert marlas.shipped_policy() == policy
    # A changed weight is written and read back; the probabilities are the robots' own.
    policy.weights[2][3, 4] += 0.5
    marlas.save_policy(tmp_path / "changed.bin", policy)
    back = marlas.load_policy(tmp_path / "changed.bin")
    assert back.weights[2][3, 4] == policy.weights[2][3, 4]
    x = np.linspace(0, 1, 49, dtype=np.float32)
    p = back.probabilities(x)
    assert p.shape == (8,) and abs(float(p.sum()) - 1) < 1e-5
    assert back.probabilities(np.stack([x, x])).shape == (2, 8)


def test_bad_keys_values_and_files_raise_naming_them(tmp_path):
    def refused(f, *needles):
        with pytest.raises(marlas.MarlasError) as e:
            f()
        for n in needles:
            assert n in str(e.value), (n, str(e.value))
        return str(e.value)

    refused(lambda: marlas.parallel_env(agentz=3), "agentz", "unknown key")
    refused(lambda: marlas.sim(seed="x"), "seed")
    refused(lambda: marlas.sim(field="nope"), "unknown field 'nope'")
    refused(lambda: marlas.sim(field="/no/such/map.csv"), "/no/such/map.csv")
    refused(lambda: marlas.sim(spec="/no/spec.toml"), "/no/spec.toml")
    refused(lambda: marlas.sim(agents=10, size="3x3"), "do not fit")
    refused(lambda: marlas.sim(controller="greedy", rules={"territory": 5.0}), "rules.territory")
    refused(lambda: marlas.parallel_env(rules={"territory": 5.0}), "rules.territory")
    refused(lambda: marlas.sim(rules={"avoidance": "paper"}), "shipped policy", "the keyword arguments ask")
    refused(lambda: marlas.parallel_env(controller="greedy"), "controller")
    refused(lambda: marlas.parallel_env(observations="pixels"), "observations='pixels'")
    refused(lambda: marlas.load_policy("/no/policy.bin"), "/no/policy.bin")
    (tmp_path / "junk.bin").write_bytes(b"hello")
    refused(lambda: marlas.load_policy(tmp_path / "junk.bin"), "junk.bin", "magic")
    refused(lambda: marlas.parallel_env(policy=tmp_path / "junk.bin"), "junk.bin")
    policy = marlas.load_policy(SHIPPED)
    policy.weights[0] = policy.weights[0][:10]
    refused(lambda: marlas.save_policy(tmp_path / "bad.bin", policy), "layer shapes")
    assert not (tmp_path / "bad.bin").exists()
    policy = marlas.load_policy(SHIPPED)
    policy.weights[1][0, 0] = np.nan
    refused(lambda: marlas.save_policy(tmp_path / "nan.bin", policy), "NaN")
    env = marlas.parallel_env(agents=2)
    refused(lambda: env.step({"robot_0": 0}), "before reset")
    env.reset(seed=1)
    refused(lambda: env.step({"robot_0": 9, "robot_1": 0}), "robot_0", "action 9")
    refused(lambda: env.step({"robot_0": 1}), "no action for robot_1")
    refused(lambda: env.step({"robot_7": 1}), "robot_7")
    # A spec file's own keys are named with the file.
    spec = tmp_path / "s.toml"
    spec.write_text("agents = 3\nbogus = 1\n")
    refused(lambda: marlas.sim(spec=spec), str(spec), "bogus")


def test_a_spec_file_and_keys_over_it(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text('field = "cshape"\nagents = 3\nseed = 4\n')
    a = marlas.sim(spec=spec, horizon=50)
    b = marlas.sim(field="cshape", agents=3, seed=4, horizon=50)
    assert a == b and a["config"]["horizon"] == 50
    env = marlas.parallel_env(spec=spec, rules={"avoidance": "paper"})
    assert env.rules["avoidance"] == "paper" and len(env.possible_agents) == 3


def test_render_gives_the_run_picture():
    env = marlas.parallel_env(render_mode="rgb_array", agents=3, horizon=20)
    env.reset(seed=2)
    while env.agents:
        env.step({a: 2 for a in env.agents})
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert img.shape[0] > 100 and img.shape[1] > 100
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 20, "a heat map with paths"
    state = env.state()
    assert state.shape == (2, 30, 30) and state[1].sum() == 3
    assert env.state_space.contains(state)
