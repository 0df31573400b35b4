"""Issue 16 §5: property-based tests of the agent contract (Hypothesis).

For every agent on the cart-pole (tiny K and H), generated observations, batches, episode starts, plan
states and hyperparameters: every call either returns finite, in-bounds float32 actions of the right
shape, or raises ``ValueError``/``TypeError`` whose message names the parameter. Inputs that are valid
by construction must be accepted; inputs that are invalid by construction must be refused.

The default run takes a few seconds. ``SOPPI_FUZZ_EXAMPLES=N`` sets the examples per property (the deep
run: ``SOPPI_FUZZ_EXAMPLES=2000``), and ``-m slow`` adds a deep test with 20× the default. The counts of a
run (cases tried, handled cleanly) are printed at the end of the module's tests:

    OMP_NUM_THREADS=1 .venv/bin/python -m pytest -q tests/test_properties.py -m "slow or not slow"
"""

import dataclasses
import math
import os
from collections import Counter

import gymnasium as gym
import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import soppi_gym  # noqa: F401  (registers the envs)
from soppi_gym import AGENTS, make_agent
from soppi_gym.core.types import MAX_ITERATIONS

ENV_ID = "soppi_gym/CartPoleSwingUp-v0"
NAMES = sorted(AGENTS)
TINY = {"num_samples": 8, "horizon": 3}
DEFAULT_EXAMPLES = 40
EXAMPLES = int(os.environ.get("SOPPI_FUZZ_EXAMPLES", DEFAULT_EXAMPLES))
COUNTS: Counter = Counter()
"""Outcomes of every generated case of this module: ``accepted``, ``refused`` (a named error) and ``tried``."""


def fuzz_settings(examples: int = EXAMPLES) -> settings:
    """Hypothesis settings of these properties: ``examples`` cases, no deadline, no example database (so
    the run writes no files into the work tree)."""
    return settings(max_examples=examples, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


_ENV = gym.make(ENV_ID)
_AGENTS = {name: make_agent(name, _ENV, seed=0, **TINY) for name in NAMES}
_OTHERS = {"horizon": {name: make_agent(name, _ENV, seed=0, num_samples=8, horizon=5) for name in NAMES},
           "float64": {name: make_agent(name, _ENV, seed=0, dtype="float64", **TINY) for name in NAMES}}


@pytest.fixture(scope="module", autouse=True)
def report_counts(request):
    """Print the module's counts when its tests are done."""
    yield
    reporter = request.config.pluginmanager.get_plugin("terminalreporter")
    capture = request.config.pluginmanager.get_plugin("capturemanager")
    clean = COUNTS["accepted"] + COUNTS["refused"]
    line = (f"fuzz: {COUNTS['tried']} cases tried, {clean} handled cleanly ({COUNTS['accepted']} accepted with "
            f"finite in-bounds actions, {COUNTS['refused']} refused with a ValueError/TypeError naming the parameter)")
    if reporter is not None and capture is not None:
        with capture.global_and_fixture_disabled():
            reporter.write_line("")
            reporter.write_line(line)
    else:  # pragma: no cover - pytest without its terminal
        print(line)


def check_call(call, valid: bool | None, names: tuple[str, ...], batch: int | None) -> None:
    """Run ``call() -> (actions, state)`` and check the contract.

    Args:
        valid: True: must be accepted; False: must be refused; None: either.
        names: the parameter names a refusal may name (one of them must be in the message).
        batch: the expected number of actions (None: one unbatched action of the action space's shape).
    """
    COUNTS["tried"] += 1
    try:
        actions, _ = call()
    except (ValueError, TypeError) as error:
        assert valid is not True, f"a valid input was refused: {error!r}"
        assert any(name in str(error) for name in names), f"the error names none of {names}: {error!r}"
        COUNTS["refused"] += 1
        return
    assert valid is not False, f"an invalid input was accepted (returned {actions!r})"
    shape = _ENV.action_space.shape if batch is None else (batch, *_ENV.action_space.shape)
    assert isinstance(actions, np.ndarray) and actions.shape == shape and actions.dtype == np.float32
    assert np.all(np.isfinite(actions))
    low, high = _ENV.action_space.low, _ENV.action_space.high
    assert np.all(actions >= low) and np.all(actions <= high)
    COUNTS["accepted"] += 1


# -- strategies ---------------------------------------------------------------------------------------------
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
moderate = st.floats(-50.0, 50.0, allow_nan=False)


@st.composite
def observations(draw):
    """``(observation, valid, batch)``: an observation or batch, and whether the contract accepts it."""
    kind = draw(st.sampled_from(["single", "batch", "list", "huge", "float32", "int", "nonfinite", "shape",
                                 "string", "complex", "reset_tuple", "dict", "none", "ragged"]))
    if kind == "single":
        return draw(hnp.arrays(np.float64, (4,), elements=moderate)), True, None
    if kind == "batch":
        n = draw(st.integers(1, 3))
        return draw(hnp.arrays(np.float64, (n, 4), elements=moderate)), True, n
    if kind == "list":
        return draw(st.lists(moderate, min_size=4, max_size=4)), True, None
    if kind == "huge":  # any finite state, however far out: still finite, bounded actions
        return draw(hnp.arrays(np.float64, (4,), elements=finite)), True, None
    if kind == "float32":
        return draw(hnp.arrays(np.float32, (4,), elements=st.floats(-50, 50, width=32))), True, None
    if kind == "int":
        return draw(hnp.arrays(np.int64, (4,), elements=st.integers(-5, 5))), True, None
    if kind == "nonfinite":
        obs = draw(hnp.arrays(np.float64, (draw(st.integers(1, 2)), 4), elements=moderate))
        obs.flat[draw(st.integers(0, obs.size - 1))] = draw(st.sampled_from([math.nan, math.inf, -math.inf]))
        return obs, False, obs.shape[0]
    if kind == "shape":
        shape = draw(st.sampled_from([(), (3,), (5,), (4, 1), (2, 3), (1, 2, 4), (0,)]))
        return draw(hnp.arrays(np.float64, shape, elements=moderate)), False, None
    if kind == "string":
        values = draw(st.lists(moderate, min_size=4, max_size=4))
        return np.array([repr(v) for v in values]), False, None
    if kind == "complex":
        return draw(hnp.arrays(np.complex128, (4,), elements=st.complex_numbers(max_magnitude=50))), False, None
    if kind == "reset_tuple":
        return (np.zeros(4), {}), False, None
    if kind == "dict":
        return {"obs": np.zeros(4)}, False, None
    if kind == "none":
        return None, False, None
    return [[0.0, 1.0], [0.0]], False, None  # ragged


@st.composite
def episode_starts(draw, n: int):
    """``(episode_start, valid)`` for a batch of ``n``."""
    kind = draw(st.sampled_from(["none", "bool", "int", "float", "list", "length", "string", "nan", "other"]))
    if kind == "none":
        return None, True
    if kind == "bool":
        return draw(hnp.arrays(np.bool_, (n,))), True
    if kind == "int":
        return draw(hnp.arrays(np.int64, (n,), elements=st.integers(0, 1))), True
    if kind == "float":
        return draw(hnp.arrays(np.float64, (n,), elements=st.sampled_from([0.0, 1.0]))), True
    if kind == "list":
        return draw(st.lists(st.booleans(), min_size=n, max_size=n)), True
    if kind == "length":
        return np.zeros(n + draw(st.integers(1, 2)), dtype=bool), False
    if kind == "string":
        return np.array(["False"] * n), False
    if kind == "nan":
        return np.full(n, math.nan), False
    return np.full(n, draw(st.sampled_from([0.5, 2.0, -1.0]))), False


# -- properties ---------------------------------------------------------------------------------------------
def _observation_property(data, name):
    agent = _AGENTS[name]
    observation, valid, batch = data.draw(observations())
    starts, starts_valid = data.draw(episode_starts(batch or 1))
    names = ("observation",) if not valid else ("episode_start",)
    expected = starts_valid if valid else False  # an invalid observation is reported before episode_start is read
    check_call(lambda: agent.predict(observation, episode_start=starts), expected, names, batch)


def _state_property(data, name):
    agent = _AGENTS[name]
    n = data.draw(st.integers(1, 2))
    observation = data.draw(hnp.arrays(np.float64, (n, 4), elements=moderate))
    _, own = agent.predict(observation)
    kind = data.draw(st.sampled_from(["own", "none", "nan", "inf", "other_planner", "other_horizon", "float64",
                                      "length", "garbage", "negative_step", "extra_carry"]))
    # mutate copies: the returned states are the agent's own, which the next example continues
    own = [dataclasses.replace(p, nominal=p.nominal.clone(), carry=dict(p.carry)) for p in own]
    state, valid = tuple(own), True
    if kind == "none":
        state = None
    elif kind in ("nan", "inf"):
        bad = own[data.draw(st.integers(0, n - 1))]
        index = data.draw(st.integers(0, bad.nominal.numel() - 1))
        bad.nominal.view(-1)[index] = math.nan if kind == "nan" else -math.inf
        valid = False
    elif kind == "other_planner":
        other = data.draw(st.sampled_from([other for other in NAMES if other != name]))
        state, valid = _AGENTS[other].predict(observation)[1], False
    elif kind in ("other_horizon", "float64"):
        state, valid = _OTHERS[kind.removeprefix("other_")][name].predict(observation)[1], False
    elif kind == "length":
        state, valid = tuple(own) * 2, False
    elif kind == "garbage":
        state = data.draw(st.sampled_from([object(), "state", 3, [None] * n, {"nominal": 0}, np.zeros(n)]))
        valid = False
    elif kind == "negative_step":
        own[0].step = -1
        valid = False
    elif kind == "extra_carry":
        own[0].carry = {**own[0].carry, "bogus": own[0].nominal.clone()}
        valid = False
    check_call(lambda: agent.predict(observation, state=state), valid, ("state",), n)


def _hyperparameter_values(name):
    """``{field: (strategy of valid values, strategy of invalid values)}`` for agent ``name``."""
    def bad(*values):
        return st.sampled_from(values)

    no_cuda = () if torch.cuda.is_available() else ("cuda",)
    fields = {
        "num_samples": (st.integers(1, 12), bad(0, -3, 2.0, "8", True, None, 10**30)),
        "horizon": (st.integers(1, 4), bad(0, -1, 3.5, "3", False)),
        "noise_sigma": (st.one_of(st.floats(1e-3, 20.0), st.floats(0.1, 5.0).map(lambda v: [v])),
                        bad(0.0, -1.0, math.nan, math.inf, "1", 1 + 1j, [1.0, 2.0], [], True)),
        "temperature": (st.floats(1e-3, 1e3), bad(0.0, -1.0, math.nan, "10", 1j)),
        "seed": (st.one_of(st.integers(-(2**63), 2**64 - 1), st.integers(0, 100).map(np.int64)),
                 bad(2**64, -(2**63) - 1, 2**70, True, 1.5, "0")),
        "device": (st.just("cpu"), bad("bogus", "", "meta", 0, None, *no_cuda)),
        "dtype": (st.sampled_from(["float32", "float64"]), bad("float16", "int64", 32)),
    }
    if name == "soppi":
        fields["svgd_steps"] = (st.integers(0, 2), bad(-1, MAX_ITERATIONS + 1, 1.0))
        fields["svgd_step_size"] = (st.floats(0.0, 2.0), bad(-0.1, math.nan, "0.5"))
    elif name == "stein_mpc":
        fields["num_particles"] = (st.integers(1, 3), bad(0, -2, "2"))
        fields["iterations"] = (st.integers(1, 2), bad(0, MAX_ITERATIONS + 1, 1.5))
    elif name == "svg_mppi":
        fields["guide_iterations"] = (st.integers(1, 2), bad(0, MAX_ITERATIONS + 1, "2"))
        fields["guide_samples"] = (st.integers(1, 6), bad(0, -1, 4.0))
    return fields


def _hyperparameter_property(data, name):
    fields = _hyperparameter_values(name)
    chosen = data.draw(st.lists(st.sampled_from(sorted(fields)), unique=True, max_size=len(fields)), label="fields")
    # mostly zero or one invalid field, so that valid configs are common too
    count = min(len(chosen), data.draw(st.sampled_from([0, 0, 1, 1, 2]), label="invalid count"))
    invalid_names = data.draw(st.permutations(chosen), label="invalid fields")[:count] if count else []
    values = dict(TINY)
    for field in chosen:
        good, wrong = fields[field]
        values[field] = data.draw(wrong if field in invalid_names else good, label=field)
    if data.draw(st.integers(0, 9), label="unknown keyword") == 0:
        values["bogus_parameter"], invalid_names = 1, [*invalid_names, "bogus_parameter"]
    names = tuple(invalid_names)
    valid = not invalid_names
    particles, samples = values.get("num_particles", 4), values["num_samples"]
    if name == "stein_mpc" and all(type(v) is int for v in (particles, samples)) and particles > samples:
        # score mode: each particle needs samples (the config may report it before a field checked later)
        valid, names = False, (*names, "num_samples", "num_particles")

    def call():
        agent = make_agent(name, _ENV, **values)
        return agent.predict(np.array([0.0, 0.0, math.pi, 0.0]))

    check_call(call, valid, names, None)


@pytest.mark.parametrize("name", NAMES)
@fuzz_settings()
@given(data=st.data())
def test_observations_and_episode_starts(name, data):
    _observation_property(data, name)


@pytest.mark.parametrize("name", NAMES)
@fuzz_settings()
@given(data=st.data())
def test_plan_states(name, data):
    _state_property(data, name)


@pytest.mark.parametrize("name", NAMES)
@fuzz_settings()
@given(data=st.data())
def test_hyperparameters(name, data):
    _hyperparameter_property(data, name)


@pytest.mark.slow
@pytest.mark.parametrize("prop", [_observation_property, _state_property, _hyperparameter_property],
                         ids=["observations", "plan_states", "hyperparameters"])
@pytest.mark.parametrize("name", NAMES)
def test_deep_fuzz(name, prop):
    """The same properties with 20× the default examples (``-m slow``)."""
    fuzz_settings(20 * EXAMPLES)(given(data=st.data())(lambda data: prop(data, name)))()
