import numpy as np

from uniexo.motion.split import split_clips


def test_split_is_about_nine_to_one_per_skill_and_seeded():
    rng = np.random.default_rng(0)
    skills = ["walk"] * 40 + ["turn"] * 20 + ["run"] * 10 + ["backward"] * 3
    heading = list(rng.uniform(-180, 180, len(skills)))
    duration = list(rng.uniform(2, 10, len(skills)))
    a = split_clips(skills, heading, duration, 0.1, seed=1)
    assert a == split_clips(skills, heading, duration, 0.1, seed=1)
    assert a != split_clips(skills, heading, duration, 0.1, seed=2)
    for skill, n in [("walk", 40), ("turn", 20), ("run", 10), ("backward", 3)]:
        test = sum(1 for s, x in zip(skills, a) if s == skill and x == "test")
        assert test == max(1, round(n / 10))


def test_split_covers_the_range_of_directions():
    # 50 turn clips from -180..180 deg: the test clips must not bunch at one end.
    heading = list(np.linspace(-180, 180, 50))
    split = split_clips(["turn"] * 50, heading, [5.0] * 50, 0.1, seed=3)
    test_heading = [h for h, s in zip(heading, split) if s == "test"]
    assert len(test_heading) == 5
    assert min(test_heading) < -90 and max(test_heading) > 90


def test_single_clip_stays_in_training():
    assert split_clips(["run"], [0.0], [3.0], 0.1, 0) == ["train"]
