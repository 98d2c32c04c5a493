"""Memory preflight: a world count that cannot fit is refused before anything is allocated,
naming what it needs and what is free; a count past any plan names the bound."""

import pytest

from warp_nutbolt.cli.main import main
from warp_nutbolt.config.sim import ConfigError, SimConfig
from warp_nutbolt.sim import memory_preflight
from warp_nutbolt.sim.memory_preflight import FOOTPRINTS, MAX_WORLDS, check_worlds_fit
from warp_nutbolt.tasks.make_env import make_env


def test_the_estimate_is_the_fixed_part_plus_the_per_world_part():
    cpu = FOOTPRINTS[("cpu", "helix", "point")]
    worlds = 1000
    need = cpu.fixed + cpu.per_world * worlds  # 300 MB + 1000 x 250 kB = 0.55 GB
    check_worlds_fit(SimConfig(worlds=worlds), free=int(need) + 1)
    with pytest.raises(ConfigError, match=r"worlds=1,000 need about 0\.6 GB of host memory .* but 0\.5 GB are free; use at most 800 worlds"):
        check_worlds_fit(SimConfig(worlds=worlds), free=int(cpu.fixed + 800.5 * cpu.per_world))


def test_make_env_refuses_worlds_that_do_not_fit_before_building(monkeypatch):
    monkeypatch.setattr(memory_preflight, "free_bytes", lambda device: 10**9)
    with pytest.raises(ConfigError, match="GB are free"):
        make_env(worlds=10_000)


def test_bench_past_the_bound_exits_2_naming_it(capsys):
    with pytest.raises(SystemExit) as info:
        main(["bench", "--worlds", "100000000", "--device", "cpu"])
    err = capsys.readouterr().err
    assert info.value.code == 2 and f"{MAX_WORLDS:,}" in err and "Traceback" not in err


def test_demo_that_does_not_fit_exits_2_naming_both_numbers(monkeypatch, capsys):
    monkeypatch.setattr(memory_preflight, "free_bytes", lambda device: 10**9)
    with pytest.raises(SystemExit) as info:
        main(["demo", "--device", "cpu", "--worlds", "50000"])
    err = capsys.readouterr().err
    assert info.value.code == 2 and "need about 12.8 GB" in err and "1.0 GB are free" in err
