"""`hic run`'s default log folder: a new one for every run, even for two started within the same second (two
runs, by hand or by a parallel test suite, never write into each other's logs)."""

from __future__ import annotations

from hic_tools.supervisor.run import fresh_logdir


def test_runs_started_within_one_second_get_folders_of_their_own(tmp_path):
    made = [fresh_logdir(tmp_path / "log" / "run") for _ in range(3)]
    assert len(set(made)) == 3 and all(p.is_dir() for p in made)
    first = made[0].name
    if made[1].name.startswith(first):  # the same second (almost always): numbered after the first
        assert made[1].name == f"{first}-2" and made[2].name == f"{first}-3"
